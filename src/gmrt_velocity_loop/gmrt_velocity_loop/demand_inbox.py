"""The drive's demand inbox: one controller's demands keyed by the tick they answer, and the stamp rules.

A demand answers exactly one tick of its controller: ``header.stamp`` is a
multiple of the controller's period, at most the drive's present sim time (no
controller can answer a tick whose encoder sample does not exist yet), later
than the last tick the drive has applied, and the first answer for its tick.
A message that breaks a rule - wrong ``controller`` field, off-grid, early,
stale or duplicate stamp - is rejected on arrival, counted with its reason in
the topic's guard and otherwise ignored: it never answers a tick, so it can
neither consume nor displace a valid demand, and the drive goes on waiting
for the answer it needs (lockstep; a controller that never gives one is
silent and meets the safe stop). A demand with a valid stamp but a bad value
(NaN, Inf, beyond the DAC range) is the controller's answer for its tick: it
is counted once and the drive holds the last good demand at that tick
(rather than waiting for another answer); no valid demand for more than
`input_timeout` of sim time and the controller is lost (the drive's safe stop,
:class:`gmrt_velocity_loop.drive_core.DriveLogic`). ROS-free; the drive node feeds it.
"""
from __future__ import annotations

__all__ = ['DemandInbox']


class DemandInbox:
    """Demands of one controller (`name`, tick `period_ns`) validated by `guard` (an InputGuard)."""

    def __init__(self, name: str, period_ns: int, guard):
        self.name = name
        self.period = int(period_ns)
        self.guard = guard
        self.topic = f'{name}/demand'
        self.answers: dict[int, float] = {}
        self.last_rejected = ''

    def offer(self, t_ns: int, value: float, controller: str, now_ns: int, done_ns: int,
              count_stale: bool = True) -> bool:
        """A message stamped t_ns arrives while the drive is at `now_ns` and has applied ticks up to
        `done_ns`. True if it is this tick's answer (a bad value included: it is counted and held)."""
        why = self._stamp_rule(t_ns, controller, now_ns, done_ns)
        if why:
            if why != 'stale' or count_stale:
                self._reject(why if why != 'stale' else
                             f'stale stamp {t_ns / 1e9:.4f} s (the drive has applied up to {done_ns / 1e9:.4f} s)')
            return False
        bad = self.guard.reason(value)
        if bad:    # the guard's reason names the topic already
            self.last_rejected = f'{bad} (tick {t_ns / 1e9:.4f} s: the last good demand is held)'
            self.guard.reject(self.last_rejected)
        self.answers[t_ns] = float(value)
        return True

    def _stamp_rule(self, t_ns: int, controller: str, now_ns: int, done_ns: int) -> str:
        if controller != self.name:
            return (f"controller field {controller!r} on {self.topic}: expected {self.name!r} "
                    f"(each controller publishes <its name>/demand)")
        if t_ns % self.period:
            return (f'off-grid stamp {t_ns / 1e9:.6f} s: a demand answers one tick, a multiple of '
                    f'{self.period / 1e9:g} s (copy the encoder sample\'s stamp)')
        if t_ns <= done_ns:
            return 'stale'
        if t_ns > now_ns:
            return (f'early stamp {t_ns / 1e9:.4f} s: the plant is at {now_ns / 1e9:.4f} s '
                    f'(answer the encoder sample you have, with its stamp)')
        if t_ns in self.answers:
            return f'duplicate stamp {t_ns / 1e9:.4f} s: the first answer for this tick stands'
        return ''

    def _reject(self, why: str) -> None:
        self.last_rejected = f'{self.topic}: {why}'
        self.guard.reject(self.last_rejected)

    def take(self, t_ns: int) -> float | None:
        """The answer for tick t_ns (None: none yet); answers up to t_ns are dropped."""
        v = self.answers.get(t_ns)
        self.drop_until(t_ns)
        return v

    def has(self, t_ns: int) -> bool:
        return t_ns in self.answers

    def drop_until(self, t_ns: int) -> None:
        for old in [t for t in self.answers if t <= t_ns]:
            del self.answers[old]

    def latest(self) -> tuple[int, float] | None:
        """Real time: the newest answer (stamp ns, value), or None."""
        if not self.answers:
            return None
        t = max(self.answers)
        return t, self.answers[t]
