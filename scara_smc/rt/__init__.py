"""The real-time loop without ROS: scheduling and the deadline clock, the runaway watchdog,
the plant's loop and the loop's verdict."""
