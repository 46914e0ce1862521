"""nsklab.host: the lab PC, in rooms.

core/      headless, knows no file format: the executive and its tick with
           the sensor and actuator stages (executive.py, stages.py), the
           runner of RPL procedures (runner.py), the lab session without files
           (session.py), the host inputs, the recorder and the one replay
           engine (recording.py), the controllers and keys (controllers.py),
           the experiment as data (spec.py) and the headless run (experiment.py)
lab/       the lab's files and the record: aaa.c, addresss.c, aaact.c,
           aaaref.c (files.py), the record and sidecar (record.py), the RPL
           procedures that read and write them and the upload (pc.py)
analysis/  replay of saved logs, plots, the thesis's report
shell/     the interactive lab PC (prompt-toolkit) and --play
cli.py     `rpl`

Where new work goes: fault injection and excitation are tick stages
(core/stages.py); sweeps of many experiments, batch/ (taking ExperimentSpec);
friction identification, identify/ (stages for its excitation, the spec for
its runs).  Import direction: shell and cli use analysis and lab, which use
core; core uses only nsklab.firmware, nsklab.plant and nsklab.traj.
"""
