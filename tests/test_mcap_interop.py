"""Every valid MCAP reads: files from the official ``mcap`` writer in each of its layouts read back exactly.

The messages of one of our episode files (a quadruped episode plus a ``/latent`` topic that only
starts half-way, so that its schema and channel are first defined in a later chunk) are written
again by ``mcap.writer.Writer`` with every combination of its options: chunked or not; no, lz4
or zstd compression; all indexes, chunk indexes only, or none; with and without statistics and
summary offsets; schemas and channels repeated in the summary or not; small and large chunks.
Each variant must pass the integrity check and give exactly our file's columns and episode.
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer

from oscdata.io.mcap import check_mcap, latent_topic, read_columns, read_episode, write_episode
from oscdata.layout import QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode

TICKS = 30
LATENT_FROM = 15  # the /latent channel first appears at this tick
INDEXES = {"all": IndexType.ALL, "chunk": IndexType.CHUNK | IndexType.METADATA, "none": IndexType.NONE}
SMALL_CHUNK, LARGE_CHUNK = 16384, 1 << 20


def _variants() -> list[tuple[bool, str, str, bool, bool, bool, bool, int]]:
    out = []
    for chunked, compression, index, stats, offsets, channels, schemas, size in itertools.product(
            (True, False), ("none", "lz4", "zstd"), INDEXES, (True, False), (True, False), (True, False),
            (True, False), (SMALL_CHUNK, LARGE_CHUNK)):
        if chunked or (compression == "none" and size == LARGE_CHUNK):  # compression and size need chunks
            out.append((chunked, compression, index, stats, offsets, channels, schemas, size))
    return out


def _id(v: tuple) -> str:
    chunked, compression, index, stats, offsets, channels, schemas, size = v
    parts = [f"chunked-{compression}-{'small' if size == SMALL_CHUNK else 'large'}" if chunked else "unchunked",
             f"index-{index}", "stats" if stats else "nostats", "offsets" if offsets else "nooffsets",
             f"repeat-{'c' if channels else ''}{'s' if schemas else ''}" if channels or schemas else "norepeat"]
    return "-".join(parts)


@pytest.fixture(scope="module")
def episode() -> Episode:
    return random_episode(QUADRUPED, TICKS, seed=21)


@pytest.fixture(scope="module")
def ours(tmp_path_factory: pytest.TempPathFactory, episode: Episode) -> Path:
    rng = np.random.default_rng(5)
    n = TICKS - LATENT_FROM
    f32 = lambda: rng.normal(size=(n, 4)).astype(np.float32)  # noqa: E731
    latent = latent_topic(f32(), f32(), f32(), np.array([2], np.uint32), f32()[:, :1], rng.uniform(0, 6, n),
                          np.arange(n) % 3, (LATENT_FROM + np.arange(n, dtype=np.int64)) * QUADRUPED.period_ns)
    path = tmp_path_factory.mktemp("interop") / "ours.mcap"
    write_episode(path, episode, [latent])
    return path


@pytest.fixture(scope="module")
def recorded(ours: Path) -> tuple[list, dict[str, dict[str, str]]]:
    """Our file's messages in log-time order (schema, channel, message) and its metadata records."""
    with open(ours, "rb") as fh:
        reader = make_reader(fh)
        messages = list(reader.iter_messages(log_time_order=True))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return messages, metadata


@pytest.fixture(scope="module")
def expected(ours: Path) -> dict:
    return read_columns(ours)


def _write_official(path: Path, recorded: tuple[list, dict], variant: tuple) -> None:
    chunked, compression, index, stats, offsets, channels, schemas, size = variant
    messages, metadata = recorded
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=size, compression=CompressionType[compression.upper()], index_types=INDEXES[index],
                   repeat_channels=channels, repeat_schemas=schemas, use_chunking=chunked, use_statistics=stats,
                   use_summary_offsets=offsets)
        w.start(profile="ros2", library="mcap-python test")
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for schema, channel, message in messages:
            # definitions registered where each channel first has a message, as recorders do
            if schema.name not in schema_ids:
                schema_ids[schema.name] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.topic not in channel_ids:
                channel_ids[channel.topic] = w.register_channel(channel.topic, channel.message_encoding,
                                                                schema_ids[schema.name], dict(channel.metadata))
            w.add_message(channel_ids[channel.topic], message.log_time, message.data, message.publish_time,
                          message.sequence)
        for name, values in metadata.items():
            w.add_metadata(name, values)
        w.finish()


@pytest.mark.parametrize("variant", _variants(), ids=_id)
def test_official_writer_variant_reads_back_exactly(tmp_path: Path, recorded: tuple, expected: dict,
                                                    episode: Episode, variant: tuple) -> None:
    path = tmp_path / "official.mcap"
    _write_official(path, recorded, variant)
    assert check_mcap(path) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no recovery: nothing is read around
        columns = read_columns(path)
        back = read_episode(path, QUADRUPED)
    assert list(columns) == list(expected)
    for topic, cols in expected.items():
        assert columns[topic].msgtype == cols.msgtype and columns[topic].fixed, topic
        assert list(columns[topic]) == list(cols), topic
        for name, values in cols.items():
            assert values.dtype == columns[topic][name].dtype and np.array_equal(values, columns[topic][name]), \
                (topic, name)
    assert back.equals(episode) and back.meta == episode.meta

