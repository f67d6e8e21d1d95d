"""Benchmarks: the paper's experiments (scripts/experiments/*.yaml) through ompl.tools.Benchmark.

`experiment` reads the YAML files; `inputs` checks them and picks the problems; `sensed` gives a
sensed set's problems their point clouds (read or rendered); `ompl_run` plans one problem (an OMPL
Benchmark over the kernel planners x samplers); `logs` writes its runs (tidy CSV rows, firewarp's
properties in OMPL's logs); `quick` builds --quick's tiny experience; `runner`
runs the missing runs of an experiment (resumable, a process pool); `report` writes the Planner
Arena database, box plots and the markdown summary. The `firewarp bench` command is
`firewarp.cli.bench`.
"""

from .experiment import Experiment, ExperimentError, PlannerSpec, ProblemSet, SamplerSpec

__all__ = ["Experiment", "ExperimentError", "PlannerSpec", "ProblemSet", "SamplerSpec"]
