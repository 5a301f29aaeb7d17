from glob import glob

from setuptools import find_packages, setup

PACKAGE = "neuroloop_nodes"

# Node executables: `ros2 run neuroloop_nodes <name>` (or `./nl run neuroloop_nodes <name>`).
NODES = {
    "fnirs_replay": "neuroloop_nodes.nodes.fnirs_replay_node:main",
    "decoder": "neuroloop_nodes.nodes.decoder_node:main",
    "sim": "neuroloop_nodes.nodes.sim_node:main",
    "learner": "neuroloop_nodes.nodes.learner_node:main",
    "recorder": "neuroloop_nodes.nodes.recorder_node:main",
    "bag_player": "neuroloop_nodes.nodes.bag_player_node:main",
    "viz": "neuroloop_nodes.nodes.viz_node:main",
    "interface_probe": "neuroloop_nodes.nodes.interface_probe:main",
    # not a ROS node, but started like one (--ros-args --params-file: its `lsl_player` section)
    "lsl_player": "neuroloop_nodes.sources.lsl:player_main",
}
# ROS-free command-line tools.
TOOLS = {
    "neuroloop": "neuroloop_nodes.tools.nl_cli:main",
    "neuroloop-decoders": "neuroloop_nodes.decoders.decoder_cli:main",
    "neuroloop-learn": "neuroloop_nodes.loop.train_cli:main",
    "neuroloop-sweep": "neuroloop_nodes.experiments.sweep_cli:main",
    "neuroloop-prepare": "neuroloop_nodes.tools.prepare:cli",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.cfg") + glob("config/*.xml")),
        (f"share/{PACKAGE}/config/sweeps", glob("config/sweeps/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py") + glob("launch/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="NeuroLoop developers",
    maintainer_email="neuroloop@example.org",
    description="NeuroLoop nodes and ROS-free core",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{k} = {v}" for k, v in {**NODES, **TOOLS}.items()],
    },
)
