"""
Real-time replanning of drone formation paths around pop-up threats.

Two layers: :mod:`formation_planner_ros.core` is the ROS-free planning core
(numpy, scipy, piqp), :mod:`formation_planner_ros.ros` holds the thin ROS 2
nodes that convert messages and call the core, and
:mod:`formation_planner_ros.tools` the command-line interface, plots and
benchmarks.
"""

__version__ = '0.1.0'
