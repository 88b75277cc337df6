"""Test session set-up: loopback-only DDS and one ROS domain id for the whole session.

Every test process (and every node process a test starts, which inherits this environment)
runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the session's own ROS_DOMAIN_ID, so no
discovery traffic leaves loopback and parallel sessions never cross-talk.
"""
import os

from scara_smc.tools.ros_env import claim_domain_id, remove_stale_shm_segments

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
remove_stale_shm_segments()  # of participants killed by earlier sessions (Fast DDS)
