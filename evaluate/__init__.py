"""Closed-loop evaluation: DeepSocNav and the baselines replace one BIWI pedestrian at a time.

``python -m evaluate.run policies=[orca,sfm,gt,cv]`` (``checkpoint=...`` adds DeepSocNav) runs one
episode per test-split pedestrian of each factory dataset and policy, and writes a report
directory. The road through it:

    config.py      the ``evaluate`` config schema (``conf/evaluate.yaml``, ``conf/policies/``)
    types.py       the records that cross the modules below (episode, rules, step, observation, row)
    datasets.py    each dataset's manifest -> its scene, crowd and split (the factory's own code)
    episodes.py    episodes from that split and the 10 Hz closed loop
    replay.py      the ground-truth crowd on the frame grid (non-reactive)
    policies/      one module per policy behind ``act(observation) -> velocity`` (+ registry.py)
    metrics.py     pure metric functions and the measures the loop updates
    workers.py     one scene runtime (planner, policies, PyBullet world) per worker process
    evaluation.py  ``run_evaluation(cfg)``: datasets -> episodes -> workers -> report
    statistics.py  percentile bootstrap over episodes: intervals, paired differences (numpy, pure)
    comparison.py  policies on the same episodes -> means with intervals, paired difference tables
    report.py, tables.py, episodes_csv.py, plots.py, video.py, paper.py   the report directory
    compare.py     ``python -m evaluate.compare``: saved reports' episodes.csv compared, no re-run
"""
