"""Long runs on Dask: cluster start-up, a 1e6-sample run on 2 warm workers, and the same run in one process."""

import time
from dataclasses import replace

if __name__ == "__main__":
    from pus3sp.params import RunConfig
    from pus3sp.studies.cluster import connect
    from pus3sp.studies.long_run import iter_case_study

    cfg = RunConfig()
    cfg = replace(cfg, case_study=replace(cfg.case_study, dt=4 / 1_000_000))
    t0 = time.perf_counter()
    eng = connect(2)
    t1 = time.perf_counter()
    print("cluster start", t1 - t0)
    n = sum(len(c.motion) for c in iter_case_study(cfg, jobs=2, engine=eng))
    t2 = time.perf_counter()
    print("1e6 on running cluster", t2 - t1, n / (t2 - t1), "samples/s")
    n = sum(len(c.motion) for c in iter_case_study(cfg, jobs=2, engine=eng))
    t3 = time.perf_counter()
    print("again (workers warm)", t3 - t2, n / (t3 - t2))
    eng.close()
    t4 = time.perf_counter()
    n = sum(len(c.motion) for c in iter_case_study(cfg, jobs=1))
    print("1 job", time.perf_counter() - t4)
