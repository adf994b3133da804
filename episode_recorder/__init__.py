"""Episode recording to LeRobot v3.0 datasets (`cdf record`) and replay (`cdf replay`).

Named episode_recorder so it cannot shadow another `recorder` package when installed.
"""
