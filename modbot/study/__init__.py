"""Studies: experiments × seeds × faults as one resumable job of independent tasks, on a local
process pool or a Ray cluster (docs/studies.md).

plan.py: study file → tasks; tasks.py: what one task does, wherever it runs; backends.py: the
local pool and Ray; runner.py: scheduling, the journal, resume; tables.py / report.py: results.
"""
