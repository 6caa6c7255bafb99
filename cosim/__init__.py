"""Co-simulation of the maglev FMUs with fmpy: the master, the paper's experiments, the report."""
