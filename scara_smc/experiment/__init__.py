"""The ``experiment`` tool, one concern per module.

- ``plan``: what a run is (values, parameter file, launcher and recorder, size), decided
  before anything starts;
- ``processes``: the node processes started, supervised and stopped;
- ``observer``: the node inside the tool that watches the graph and feeds the recorder;
- ``bag``: the rosbag2 writer, shared with the standalone ``recorder``;
- ``recording``: this process's side of a run (observer, recorder, drain, bag checks);
- ``external``: nodes that run elsewhere (``--external``);
- ``run``: the run's phases (connect, start, progress, facts);
- ``cli``: the command line, the report and the exit code.
"""
