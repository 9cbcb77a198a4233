# Sidereal tracking (15 arcsec/s ramp, seed section 2.3) in a gusty 10 m/s wind, classical position loop.
# gmrt up config/scenarios/sidereal_wind.yaml --record out/sidereal_wind
name: sidereal_wind
description: steady sidereal track from t = 0 under Davenport gusts (10 m/s, 15 % turbulence); swap to lqg with `ros2 param set /drive controller lqg`
params: ../azimuth.yaml
overrides: {}
duration: 600.0            # s of sim time (about 2.5 min wall in lockstep)
initial: tracking          # steady tracking of the ramp's rate against the first wind sample
controller: position_loop
switches: []
reference: {kind: ramp, rate: 7.27220521664e-05, t0: 0.0, start: 0.0}   # rad/s: 15 arcsec/s
test_input: {kind: zero}
wind: {mean_speed: 10.0, turbulence: 0.15, torque_coefficient: 1000.0, seed: 1}   # m/s, 1, N m/(m/s)^2 (assumption), seed
graph: {mode: lockstep, exchange_rate: 200.0, state_rate: 100.0, wind_rate: 20.0, clock_rate: 100.0, tacho_mode: linear}
