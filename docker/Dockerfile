# NeuroLoop on a full ROS 2 Jazzy install (ros2 run / ros2 launch / ros2 bag).
# Build from the repository root:  docker build -f docker/Dockerfile -t neuroloop .
FROM ros:jazzy-ros-base
SHELL ["/bin/bash", "-c"]
RUN apt-get update && apt-get install -y --no-install-recommends \
      python3-venv python3-dev ros-jazzy-rosbag2-storage-mcap ros-jazzy-launch-ros \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /neuroloop
COPY . .
# rclpy comes from /opt/ros/jazzy; the venv adds torch, MuJoCo and the rest.
RUN source /opt/ros/jazzy/setup.bash && NEUROLOOP_SYSTEM_ROS=1 scripts/setup.sh
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
CMD ["bash", "-c", "source ros2_ws/install/setup.bash && ros2 launch neuroloop_nodes loop.launch.py"]
