"""Build script for the ``dragline_perception`` ROS 2 (ament_python) package.

One distribution installs both Python packages: ``dragline_perception`` (onboard stereo
perception, ROS 2 node) and ``dragline_sim`` (offline DEM excavation simulation, ROS-free).
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dragline_perception"
SHARE = f"share/{PACKAGE}"

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Onboard perception and offline DEM excavation simulation for walking draglines",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(exclude=["test", "test.*", "bench", "bench.*", "docs", "docs.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (SHARE, ["package.xml"]),
        (f"{SHARE}/msg", sorted(glob("msg/*.msg"))),
        (f"{SHARE}/scenarios", sorted(glob("scenarios/*.toml"))),
        (f"{SHARE}/scenarios/bucket", sorted(glob("scenarios/bucket/*.toml"))),
    ],
    # The bundled model, its card and the stereo sample bag live inside the Python package so
    # that the node finds them next to its code in an editable or a colcon install alike.
    package_data={
        PACKAGE: [
            "models/dragnet.pt",
            "models/MODEL_CARD.md",
            "models/model_card.json",
            "models/dragnet_bundled.toml",
            "sample_data/stereo_cycle/*",
            "node/fastdds_large_images.xml",
        ],
        "dragline_sim": ["calibration/data/*.csv"],
    },
    install_requires=["setuptools"],
    zip_safe=False,
    # ``dragline`` subcommands and loop models are found through these groups, so that
    # dragline_sim never imports dragline_perception and another installed package can add a
    # command or a model by declaring an entry point of its own. A command's help line is the
    # first line of its function's docstring (else its module's), read without importing it.
    entry_points={
        "console_scripts": [
            "detector = dragline_perception.node.detector:main",
            "dragline = dragline_perception.cli:main",
        ],
        "dragline.commands": [
            "demo = dragline_perception.demo:main",
            "sim = dragline_sim.cli:main",
            "sim-demo = dragline_sim.demo:main",
            "bucket = dragline_sim.bucket.cli:main",
            "calibrate = dragline_sim.calibration.cli:main",
            "loop = dragline_sim.loop.cli:main",
            "synth = dragline_perception.data.synthetic:main",
            "train = dragline_perception.training.cli:main",
            "sample-bag = dragline_perception.bags.sample:main",
            "replay = dragline_perception.bags.replay:main",
            "ranging-accuracy = dragline_perception.bags.accuracy:main",
            "evaluate = dragline_perception.training.evaluate:main",
            "play = dragline_perception.node.bag_player:main",
            "hparams = dragline_perception.training.experiment:main",
        ],
        "dragline.loop_models": [
            "stereo_ranging = dragline_perception.loop_models:StereoRangingModel",
            "newlands_payload = dragline_sim.loop.newlands_model:NewlandsPayloadModel",
            "triaxial_friction = dragline_sim.loop.triaxial_model:TriaxialFrictionModel",
            "dem_tool_force = dragline_sim.loop.tool_force_model:ToolForceModel",
        ],
        "dragline.loop_examples": [
            "stereo_ranging = dragline_perception.loop_survey:write_example_survey",
        ],
    },
)
