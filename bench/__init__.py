"""Benchmarks of the factory, the trainer's loader and training, and the evaluator: ``python -m bench.run``.

Each benchmark is a small module returning :class:`bench.report.Section` objects; ``bench.run``
picks them by name, times them on this machine and rewrites their sections of ``BENCHMARKS.md``
(other sections are kept). Modules:

``machine``   nproc, CPU model, load average, date, commit.
``workloads`` the frames measured: a Hotel replay slice and a dense synthetic crowd.
``render``    bare TinyRenderer loop vs naive factory vs optimised factory on the same frames.
``scaling``   ``run_factory`` with workers=1 and workers=2 on the same slice; full-scene runs.
``pending``   entries owned by other packages (loader, trainer, evaluator), through their ``bench`` hooks.
``synthetic`` the synthetic-agent simulation alone (planning + ORCA, no rendering).
``ray_overhead`` ``executor=ray`` vs ``executor=local`` (its own command: ``python -m bench.ray_overhead``).
``report``    markdown tables and the section splice into BENCHMARKS.md.
"""
