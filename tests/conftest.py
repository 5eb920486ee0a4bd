"""Shared fixtures and settings for the phalanx test suite.

* matplotlib runs headless (Agg backend), set before anything imports pyplot;
* the hypothesis profile "ci" (no deadline, 100 examples) is loaded by default; choose
  another with ``HYPOTHESIS_PROFILE=dev`` (registered below with fewer examples);
* the paper's scenario and its two simulations (zoh and continuous) are computed once per
  session, since several test modules look at them (tests must not modify them);
* DDS (cyclonedds) is confined to the loopback interface with multicast off for the whole
  session and every process it starts, before anything can create a participant: the tests
  never send anything off this machine.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

LOOPBACK_XML = """<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
"""
_dds_config = Path(tempfile.mkdtemp(prefix="phalanx-dds-")) / "cyclonedds.xml"
_dds_config.write_text(LOOPBACK_XML)
os.environ["CYCLONEDDS_URI"] = _dds_config.as_uri()

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    deadline=None,
    max_examples=100,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, max_examples=20)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


#: The paper's section IV numbers (ERRATA.md), written out independently of the code.
PAPER_V, PAPER_W = 0.1, 0.4
PAPER_T1 = 2.0 * np.pi / PAPER_W  # one loop of the figure-8, s
PAPER_START = (0.0, 0.0, np.pi / 2)


def central_diff(f, t, h):
    """Fourth-order central difference f'(t) ~ (f(t-2h) - 8f(t-h) + 8f(t+h) - f(t+2h))/(12h).

    ``f`` maps an array of times to an array (or a tuple of arrays) of the same leading shape.
    """
    t = np.asarray(t, dtype=float)
    vals = [f(t + k * h) for k in (-2, -1, 1, 2)]
    if isinstance(vals[0], tuple):
        return tuple(
            (a - 8.0 * b + 8.0 * c - d) / (12.0 * h) for a, b, c, d in zip(*vals, strict=True)
        )
    a, b, c, d = (np.asarray(v, dtype=float) for v in vals)
    return (a - 8.0 * b + 8.0 * c - d) / (12.0 * h)


@pytest.fixture(scope="session")
def fd():
    """The fourth-order central difference :func:`central_diff`."""
    return central_diff


@pytest.fixture(scope="session")
def paper_scenario():
    import phalanx

    return phalanx.load_scenario("paper")


@pytest.fixture(scope="session")
def paper_zoh(paper_scenario):
    import phalanx

    return phalanx.simulate(paper_scenario)


@pytest.fixture(scope="session")
def paper_continuous(paper_scenario):
    import phalanx

    return phalanx.simulate(paper_scenario, mode="continuous")


@pytest.fixture(scope="session")
def paper_reference():
    """The paper's virtual leader built directly from its numbers (not from the TOML)."""
    from phalanx.references import SegmentsReference

    return SegmentsReference(
        PAPER_START, [(PAPER_T1, PAPER_V, PAPER_W), (PAPER_T1, PAPER_V, -PAPER_W)]
    )
