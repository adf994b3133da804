"""Live rerun monitoring of every stream of the rig (`cdf monitor`).

Named rig_monitor so it cannot shadow the unrelated `monitor` package on PyPI.
"""
