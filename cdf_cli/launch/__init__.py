"""Starting many `cdf` processes: the supervisor, rig files (`cdf launch`) and the demo (`cdf demo`)."""
