# rosdep keys of the project's pip-only dependencies (docs/architecture.md "Packages"), for a full ROS 2 Jazzy
# install whose rosdep sources do not define them:
#   echo "yaml file://$PWD/docs/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-shake-table.list
#   rosdep update && rosdep install --from-paths src --ignore-src -y
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-openseespy-pip:
  debian:
    pip:
      packages: [openseespy]
  ubuntu:
    pip:
      packages: [openseespy]
python3-rosbags-pip:
  debian:
    pip:
      packages: [rosbags]
  ubuntu:
    pip:
      packages: [rosbags]
python3-optuna-pip:
  debian:
    pip:
      packages: [optuna]
  ubuntu:
    pip:
      packages: [optuna]
