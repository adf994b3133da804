"""Link profiles: what an impaired network between the operator and the robot PC looks like."""

from __future__ import annotations

from dataclasses import dataclass

from cdf_fabric.errors import ConfigError


@dataclass(frozen=True)
class LinkProfile:
    """One direction's impairments (applied the same way in both directions).

    delay_ms +- jitter_ms is added per frame by the layer-2 relay (uniform
    jitter; frames keep their order unless `reorder` is set); loss_pct is
    dropped at random by iptables on each receiving host's INPUT chain;
    rate_mbit caps each direction with a tc token bucket; every ~stall_every_s
    (+-20 %) the link stalls for stall_ms: frames are held, then released in a
    burst, as a Wi-Fi link does while it retries.
    """

    name: str
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss_pct: float = 0.0
    rate_mbit: float = 0.0          # 0 = uncapped
    stall_every_s: float = 0.0      # 0 = no stalls
    stall_ms: float = 0.0
    reorder: bool = False

    def __post_init__(self) -> None:
        if min(self.delay_ms, self.jitter_ms, self.loss_pct, self.rate_mbit, self.stall_every_s, self.stall_ms) < 0:
            raise ConfigError(f"profile {self.name}: every figure must be >= 0")
        if self.jitter_ms > self.delay_ms:
            raise ConfigError(f"profile {self.name}: jitter ({self.jitter_ms} ms) above delay ({self.delay_ms} ms)")
        if self.loss_pct >= 100:
            raise ConfigError(f"profile {self.name}: loss must be below 100 %")

    @property
    def needs_relay(self) -> bool:
        return self.delay_ms > 0 or self.stall_every_s > 0


PROFILES: dict[str, LinkProfile] = {p.name: p for p in (
    LinkProfile("lan"),
    LinkProfile("wifi", delay_ms=5, jitter_ms=5, loss_pct=1.0, rate_mbit=50, stall_every_s=10, stall_ms=150),
    LinkProfile("wan", delay_ms=40, jitter_ms=10, loss_pct=0.5, rate_mbit=20),
    LinkProfile("bad", delay_ms=80, jitter_ms=40, loss_pct=3.0, rate_mbit=5),
)}


def profile(name: str) -> LinkProfile:
    """A named profile, or a ConfigError listing the known ones."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ConfigError(f"unknown link profile {name!r}; known: {', '.join(PROFILES)}") from None
