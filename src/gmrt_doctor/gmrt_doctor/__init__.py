"""The mismatch doctor: locate where a simulation and a recording differ, name the
physics the model leaves out, fit it, and write the improved model back.

Modules, one concept each:

* :mod:`.recording`  the in-memory recording of one test, and its validation
* :mod:`.signals`    test signals from specs (the seed's tests and the bench's composite test)
* :mod:`.bagio`      bag <-> recording
* :mod:`.replay`     drive the model with the recorded inputs (and a simulator cache)
* :mod:`.locate`     noise floors, windows, bands, amplitude regimes of the residual
* :mod:`.effects`    the candidate library: parameterised extensions of the model
* :mod:`.fit`        grey-box fits of each candidate on the nonlinear closed loop
* :mod:`.score`      held-out scoring, ranking and the `none` verdict
* :mod:`.diagnose`   the pipeline from a recording to a diagnosis
* :mod:`.report`     report.html, diagnosis.json, model.yaml
* :mod:`.cli`        ``gmrt doctor``
* :mod:`.bench`      ``gmrt doctor-bench``
"""
