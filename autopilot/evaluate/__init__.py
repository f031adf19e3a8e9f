"""Evaluation of the whole stack: standard manoeuvres and their metrics (:mod:`.manoeuvres`),
shared by ``bench/control_eval.py`` and the Monte-Carlo campaigns of ``rov evaluate``
(:mod:`.campaign`, :mod:`.results`, :mod:`.executors`, and the report: :mod:`.report`,
:mod:`.summary`, :mod:`.plots`)."""
