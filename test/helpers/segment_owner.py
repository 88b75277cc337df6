"""A helper process of test_shm_cleanup.py. (run by test_shm_cleanup.py)."""
import time

import rclpy

rclpy.init()
node = rclpy.create_node('segment_owner')
print('ready', flush=True)
time.sleep(120)
