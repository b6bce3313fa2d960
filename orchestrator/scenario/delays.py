"""A robot's ``delays`` table (its network link, docs/delays.md) and ``filter.site``: keys and parsing."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .collect import Collector
from .keys import FILTER_KEYS, FILTER_SITES, Key

#: Keys of ``delays.command`` and ``delays.feedback``.
CHANNEL_KEYS: dict[str, Key] = {
    "delay": Key(0.0, "s", "float", "constant part of the delay, >= 0; a packet's delay is rounded to "
                                    "the nearest step"),
    "jitter": Key(0.0, "s", "float", "each packet is late by a further uniform draw in [0, jitter], >= 0; "
                                     "never reordered"),
    "loss": Key(0.0, "", "float", "probability that a packet is lost, in [0, 1]; the receiver holds "
                                  "the newest value received"),
    "buffer": Key(False, "", "bool", "a playout buffer: every packet arrives exactly delay + jitter after "
                                     "it was sent (rounded to the nearest step), a constant delay"),
}
#: Keys of a robot's ``delays`` table.
DELAYS_KEYS: dict[str, Key] = {
    "command": Key({}, "", "table", "operator -> robot channel: v_ref, omega_ref at site \"robot\", "
                                    "v_filter, omega_filter at site \"operator\""),
    "feedback": Key({}, "", "table", "robot -> operator channel: x, y, theta, v, omega as the operator "
                                     "perceives them, and the force at site \"robot\""),
    "seed": Key(0, "", "int", "seed of the channels' random streams (jitter and loss), >= 0"),
}


@dataclass(frozen=True)
class ChannelConfig:
    """One channel: ``delay`` and ``jitter`` in s, ``loss`` a probability, ``buffer`` whether a
    playout buffer holds every packet to delay + jitter (docs/delays.md)."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    buffer: bool = False

    @property
    def ideal(self) -> bool:
        """Whether every packet arrives at once."""
        return self.delay == 0 and self.jitter == 0 and self.loss == 0

    def constant_steps(self, h: float) -> int | None:
        """The steps every packet travels when that number is the same for all (no jitter, or a
        buffer): round((delay + jitter) / h) as the channel rounds; None when jitter varies it."""
        if self.jitter == 0 or self.buffer:
            return math.floor((self.delay + self.jitter) / h + 0.5)
        return None

    def table(self) -> dict:
        """The channel as its TOML table; ``buffer`` only when set, so that a table without it
        reads back the same (and old replay files stay byte-identical)."""
        out = {"delay": self.delay, "jitter": self.jitter, "loss": self.loss}
        if self.buffer:
            out["buffer"] = True
        return out


@dataclass(frozen=True)
class DelaysConfig:
    """A robot's link: the ``command`` and ``feedback`` channels and the ``seed`` of their streams."""

    command: ChannelConfig = field(default_factory=ChannelConfig)
    feedback: ChannelConfig = field(default_factory=ChannelConfig)
    seed: int = 0

    def table(self) -> dict:
        """The link as its TOML table (what replay.toml keeps; see :meth:`ChannelConfig.table`)."""
        return {"command": self.command.table(), "feedback": self.feedback.table(), "seed": self.seed}


def parse_delays(table, prefix: str, c) -> DelaysConfig | None:
    """A robot's ``delays`` (``prefix`` is ``robots[i].delays.``); problems go to collector ``c``."""
    if table is None:
        return None
    if not isinstance(table, dict):
        c.add(prefix.rstrip("."), table, "must be a table: delays = { command = { delay = 0.1 }, seed = 1 }")
        return None
    c.unknown(table, DELAYS_KEYS, prefix)
    channels = {}
    for name in ("command", "feedback"):
        sub = table.get(name, {})
        key = f"{prefix}{name}"
        if not isinstance(sub, dict):
            c.add(key, sub, "must be a table: { delay = 0.1, jitter = 0.02, loss = 0.01 } (s, s, probability)")
            sub = {}
        c.unknown(sub, CHANNEL_KEYS, key + ".")
        delay = c.key(sub, "delay", CHANNEL_KEYS, key + ".", minimum=0.0)
        jitter = c.key(sub, "jitter", CHANNEL_KEYS, key + ".", minimum=0.0)
        loss = c.key(sub, "loss", CHANNEL_KEYS, key + ".", minimum=0.0)
        if loss > 1:
            c.add(key + ".loss", loss, "must be a probability, in [0, 1]")
        buffer = sub.get("buffer", CHANNEL_KEYS["buffer"].default)
        if not isinstance(buffer, bool):  # a TOML boolean only: 1 or "yes" say nothing certain
            c.add(key + ".buffer", buffer, "must be true or false (a playout buffer at delay + jitter)")
            buffer = False
        channels[name] = ChannelConfig(delay, jitter, loss, buffer)
    seed = table.get("seed", DELAYS_KEYS["seed"].default)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        c.add(prefix + "seed", seed, "must be an integer >= 0")
        seed = 0
    return DelaysConfig(channels["command"], channels["feedback"], seed)


def parse_site(table: dict, c, key: str = "filter.site") -> str:
    """``filter.site`` of a ``[filter]`` table."""
    site = table.get("site", FILTER_KEYS["site"].default)
    if site not in FILTER_SITES:
        c.add(key, site, f"must be one of {list(FILTER_SITES)}")
        return FILTER_KEYS["site"].default
    return site


def link_problems(file: str, delays, site) -> list:
    """The problems of a sweep config's ``delays`` table and ``site`` (keys ``delays.…``, ``site``)."""
    c = Collector(file)
    parse_delays(delays, "delays.", c)
    parse_site({"site": site}, c, "site")
    return c.problems
