"""The ROS-free runs: the closed loop, simulate, the sweep (in process and on Dask),
robustness and the paper's claims."""
