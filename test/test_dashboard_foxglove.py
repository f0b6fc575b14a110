"""Live viewing in Foxglove: the dashboard's Foxglove SDK server carries the fleet message
as the node's own CDR bytes. A WebSocket client (aiohttp, the Foxglove protocol's
subprotocol foxglove.sdk.v1) subscribes to the fleet channel and decodes one message with
an independent CDR reader (rosbags)."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
from pathlib import Path

import pytest

pytest.importorskip("foxglove")
aiohttp = pytest.importorskip("aiohttp")

from cable_gallop_ros.bag.reading import read_bag  # noqa: E402
from cable_gallop_ros.dashboard import topics as names  # noqa: E402
from cable_gallop_ros.dashboard.bag_feed import BagFeed  # noqa: E402
from cable_gallop_ros.dashboard.foxglove_live import FoxgloveLive  # noqa: E402
from cable_gallop_ros.dashboard.state import DashboardState  # noqa: E402
from cable_gallop_ros.outputs import FLEET_DATA_OFFSET, FLEET_FIELDS  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
STORM = REPO / "bags" / "storm.mcap"


def subscribe(channel: dict) -> str:
    return json.dumps({"op": "subscribe",
                       "subscriptions": [{"id": 7, "channelId": channel["id"]}]})


async def _one_fleet_message(url: str, topic: str, timeout: float = 20.0) -> tuple[dict, bytes]:
    """(the advertised channel, the payload of the first message on ``topic``)."""
    async with aiohttp.ClientSession() as session, session.ws_connect(
            url, protocols=("foxglove.sdk.v1",), timeout=aiohttp.ClientWSTimeout(
                ws_close=5.0)) as ws:
        assert ws.protocol == "foxglove.sdk.v1"
        channel = None
        async with asyncio.timeout(timeout):
            async for msg in ws:
                if msg.type == aiohttp.WSMsgType.TEXT:
                    op = json.loads(msg.data)
                    if op.get("op") == "advertise" and channel is None:
                        for advertised in op["channels"]:
                            if advertised["topic"] == topic:
                                channel = advertised
                                await ws.send_str(subscribe(channel))
                    elif (op.get("op") == "status" and channel is not None
                          and "Unknown channel" in op.get("message", "")):
                        # The SDK (0.30) may advertise a channel a moment before it
                        # accepts subscriptions to it: ask again.
                        await asyncio.sleep(0.2)
                        await ws.send_str(subscribe(channel))
                elif msg.type == aiohttp.WSMsgType.BINARY and msg.data[0] == 0x01:
                    opcode, subscription, _ = struct.unpack_from("<BIQ", msg.data)
                    assert subscription == 7
                    return channel, bytes(msg.data[13:])
                elif msg.type in (aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.ERROR):
                    break
    raise AssertionError("no fleet message arrived")


def test_a_foxglove_client_subscribes_and_decodes_the_fleet_message():
    from rosbags.typesys import Stores, get_typestore

    live = FoxgloveLive(0)
    state = DashboardState()
    feed = BagFeed(STORM, state, rate=50.0, loop=True, raw=live)
    stop = threading.Event()
    player = threading.Thread(target=feed.run, args=(stop.is_set,), daemon=True)
    try:
        player.start()
        channel, payload = asyncio.run(_one_fleet_message(live.url, feed.fleet_topic))
    finally:
        stop.set()
        player.join(timeout=10.0)
        live.stop()
    try:
        # The bytes are the node's (here the replay's, which writes the node's encoding).
        recorded = {m.data for m in read_bag(feed.played, topics={feed.fleet_topic})}
    finally:
        feed.close()
    assert channel["encoding"] == "cdr"
    assert channel["schemaName"] == names.FLEET_TYPE
    assert channel["schemaEncoding"] == "ros2msg"
    assert payload in recorded
    message = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(payload, names.FLEET_TYPE)
    stays, fields = names.parse_fleet_labels([d.label for d in message.layout.dim])
    assert stays == ("seed_2c",) and fields == FLEET_FIELDS
    level = message.data[FLEET_DATA_OFFSET + fields.index("level")]
    assert names.level_word(level) in names.LEVEL_WORDS.values()
    assert len(message.data) == FLEET_DATA_OFFSET + len(fields)
