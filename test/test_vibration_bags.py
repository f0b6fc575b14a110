"""The bundled vibration bags: size, content and recipe. (Their regeneration from the
recipe: doc/bags.md's synth-vibration command, run by test_docs_commands.py, writes the
calm bag's first minute and compares it with the bundled one message for message.)"""

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from cable_gallop_ros.bag.encoding import IMU_TYPE, WRENCH_TYPE
from cable_gallop_ros.vibration_bags import (
    METADATA_NAME,
    UNBUNDLED_PRESETS,
    VIBRATION_PRESETS,
    read_vibration_bag,
)

BAGS = Path(__file__).resolve().parent.parent / "bags"


def test_every_preset_but_the_large_ones_is_bundled():
    bundled = {p.name.removeprefix("vibration_").removesuffix(".mcap")
               for p in BAGS.glob("vibration_*.mcap")}
    assert bundled == set(VIBRATION_PRESETS) - UNBUNDLED_PRESETS


@pytest.mark.parametrize("name", sorted(VIBRATION_PRESETS.keys() - UNBUNDLED_PRESETS))
def test_bag_is_small_valid_and_carries_its_recipe(name):
    path = BAGS / f"vibration_{name}.mcap"
    recipe = VIBRATION_PRESETS[name]
    forces = 0 if recipe.load_cell is None else int(recipe.wind.duration
                                                      * recipe.load_cell.rate) + 1
    messages = (int(recipe.wind.duration * recipe.sensor.rate) + 1
                + 2 * (int(recipe.wind.duration * recipe.wind.rate) + 1) + forces)
    # A few MB at most (the onset bag's day: 4.5 MB), about 35 bytes per message with
    # its index.
    assert path.stat().st_size < min(5 * 1024 * 1024, 40 * messages)
    with path.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        assert schemas[IMU_TYPE] == "ros2msg"
        topics = {c.topic: summary.schemas[c.schema_id].name
                  for c in summary.channels.values()}
        counts = summary.statistics.channel_message_counts
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert topics == {"/wind/speed": "std_msgs/msg/Float64",
                      "/wind/direction": "std_msgs/msg/Float64", recipe.accel_topic: IMU_TYPE
                      } | ({} if not forces else {recipe.force_topic: WRENCH_TYPE})
    by_topic = {c.topic: counts[c.id] for c in summary.channels.values()}
    if forces:
        assert by_topic[recipe.force_topic] == forces
    assert by_topic[recipe.accel_topic] == int(recipe.wind.duration * recipe.sensor.rate) + 1
    assert by_topic["/wind/speed"] == int(recipe.wind.duration * recipe.wind.rate) + 1
    assert meta[METADATA_NAME]["command"] == (
        f"cable-gallop synth-vibration bags/vibration_{name}.mcap --preset {name}")
    bag = read_vibration_bag(path)
    stamps, readings, frame = bag.accel[recipe.accel_topic]
    assert frame == recipe.sensor.frame_id
    assert np.all(np.diff(stamps) == int(1e9 / recipe.sensor.rate))
    assert bag.undecodable == 0 and not bag.report.losses()


def test_the_load_cell_bag_is_the_calm_record_with_a_load_cell():
    """Its accelerometer and wind are the calm bag's, message for message; its load cell
    reads the simulated stay's static tension at the lower anchorage."""
    from cable_gallop_ros.mechanics.catenary import solve_static
    from cable_gallop_ros.vibration.tension import tensions
    from cable_gallop_ros.vibration_bags import stay_config

    calm = read_vibration_bag(BAGS / "vibration_calm.mcap")
    cell = read_vibration_bag(BAGS / "vibration_load_cell.mcap")
    topic = cell.recipe.accel_topic
    for mine, theirs in zip(cell.accel[topic][:2], calm.accel[topic][:2]):
        np.testing.assert_array_equal(mine, theirs)
    np.testing.assert_array_equal(cell.scalars["/wind/speed"][1], calm.scalars["/wind/speed"][1])
    stamps, forces = cell.forces[cell.recipe.force_topic]
    true = tensions(solve_static(stay_config(cell.recipe).cable))["lower"]
    assert abs(forces[0].mean() / true - 1.0) < 1e-4  # 0.2 % noise over 10801 readings
    assert np.std(forces[0]) / true == pytest.approx(0.002, rel=0.05)
    assert np.all(forces[1:] == 0.0) and np.all(np.diff(stamps) == 1_000_000_000)
