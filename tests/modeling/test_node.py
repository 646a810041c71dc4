"""The modelling coroutine on the memory bus: clouds in, models out, profile switch, bad clouds."""

import asyncio

import numpy as np
import pytest

from modeling.clouds import quadratic_cloud
from schemas.base import Header
from schemas.messages import CableCloud, CableModel, CableProfileSelect
from service.clock import MonotonicClock
from service.config import ServiceConfig
from service.modeling.node import ModelingNode


def _cloud(points, stamp_ns, found=True, reason=""):
    return CableCloud(header=Header(stamp_ns=stamp_ns), found=found, reason=reason, points_m=points)


async def _next_model(latest, put, timeout_s=5.0):
    for _ in range(50):  # the subscriber may not be matched yet: put until a model comes
        put()
        msg = await latest.wait_new(0.1)
        if msg is not None:
            return msg
    raise AssertionError("no model/cable")


@pytest.mark.timeout(30)
async def test_clouds_in_models_out(memory_bus):
    cfg = ServiceConfig().modeling.model_copy(update={"thread_min_points": 500})
    node = ModelingNode(cfg, memory_bus, MonotonicClock())
    task = asyncio.create_task(node.run())
    try:
        clouds = memory_bus.publisher("perception/cable_cloud", CableCloud)
        profile = memory_bus.publisher("model/profile", CableProfileSelect)
        models = memory_bus.latest("model/cable", CableModel)
        pts = quadratic_cloud(n=1000)
        m = await _next_model(models, lambda: clouds.put(_cloud(pts, 111)))
        assert m.valid and m.cloud_stamp_ns == 111 and m.profile == "power"
        assert m.samples_m.shape == (10, 3) and m.T_world_tip is not None
        assert m.T_world_tip.position_m[1] < pts[:, 1].min()  # extended beyond p1 to the wall

        profile.put(CableProfileSelect(header=Header(stamp_ns=1), profile="hdmi"))
        for _ in range(50):
            m = await _next_model(models, lambda: clouds.put(_cloud(pts, 222)))
            if m.profile == "hdmi":
                break
        assert m.profile == "hdmi" and m.valid
        assert 0.12 <= m.grasp_arc_length_m <= 0.24

        m = await _next_model(models, lambda: clouds.put(_cloud(pts[:5], 333)))
        assert not m.valid and "5 points" in m.reason and m.T_world_tip is None
        m = await _next_model(
            models, lambda: clouds.put(_cloud(np.empty((0, 3), np.float32), 444, False, "no box"))
        )
        assert not m.valid and "no box" in m.reason and m.cloud_stamp_ns == 444
        assert node.counts["not_found"] >= 1 and node.counts["errors"] == 0
        assert not task.done()
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)


async def test_step_survives_a_defect(monkeypatch):
    import service.modeling.node as node_mod

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(node_mod, "fit_cable", broken)
    node = ModelingNode(ServiceConfig().modeling, bus=None, clock=MonotonicClock())
    m = await node.step(_cloud(quadratic_cloud(n=100), 5))
    assert not m.valid and "ZeroDivisionError" in m.reason and node.counts["errors"] == 1


async def test_the_measured_plug_tip_rides_on_valid_and_invalid_models():
    """The task's after-release verdict reads perception's plug tip from the model stream, so
    it must be there even when the cable itself cannot be fitted."""
    node = ModelingNode(ServiceConfig().modeling, bus=None, clock=MonotonicClock())
    bare = await node.step(_cloud(quadratic_cloud(n=2000), 4))
    plug = tuple(bare.T_world_tip.position_m)  # a plug where the cable ends
    good = _cloud(quadratic_cloud(n=2000), 5).model_copy(update={"plug_tip_m": plug})
    few = _cloud(quadratic_cloud(n=5), 6).model_copy(update={"plug_tip_m": plug})
    m_good, m_few = await node.step(good), await node.step(few)
    assert m_good.valid and m_good.plug_tip_m == pytest.approx(plug)
    assert not m_few.valid and m_few.plug_tip_m == pytest.approx(plug)
    assert (await node.step(_cloud(quadratic_cloud(n=2000), 7))).plug_tip_m is None
    # a plug the curve does not lead to: the model is refused, the plug still rides on it
    off = (plug[0] + 0.1, plug[1], plug[2])
    away = _cloud(quadratic_cloud(n=2000), 8).model_copy(update={"plug_tip_m": off})
    m_away = await node.step(away)
    assert not m_away.valid and "no longer fits the plug" in m_away.reason
    assert m_away.plug_tip_m == pytest.approx(off)
