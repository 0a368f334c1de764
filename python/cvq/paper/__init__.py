"""The paper's application: section 4 of Takahashi, Takeda and Asada (1999) on cvq/BallChase-v0.

``args`` (the run's settings and their checks), ``experiment`` (the reproduction in named
stages, passing one ``Run``), ``evaluation`` (the step-response protocol), ``metrics`` (what
``metrics.json`` says), ``plots`` (figures 5-9), ``study`` (many seeds and settings),
``provenance`` (the command, commit, versions and machine a result keeps), ``shoot``,
``shoot_eval`` and ``shoot_plots`` (the shooting experiment on cvq/BallShoot-v0, ``--task shoot``:
docs/shoot.md), ``results``
(``docs/results.md`` from the JSON files) and ``cli`` (``cvq reproduce``, ``cvq study``). The library (``cvq.Agent``, ``cvq.data``, the learners)
knows nothing of it.
"""
