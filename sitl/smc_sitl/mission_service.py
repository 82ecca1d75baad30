"""The mission protocol on the links: MISSION_* messages to the mission store
(:mod:`smc_sitl.mission`) and its replies back, upload retries, MISSION_CURRENT."""

from __future__ import annotations

import time

from smc_sitl.mavlink_encode import encode_mission
from smc_sitl.mavlink_inbound import MissionIn
from smc_sitl.mavlink_link import Link
from smc_sitl.mission import Reply
from smc_sitl.vehicle import Vehicle


class MissionService:
    """MISSION_* of one vehicle over its links (an upload's replies go where it came from)."""

    def __init__(self, vehicle: Vehicle, links: list[Link]) -> None:
        self.vehicle = vehicle
        self.links = links
        self._upload_link: Link | None = None

    def handle(self, link: Link, src_sys: int, src_comp: int, m: MissionIn) -> None:
        mp = self.vehicle.mission
        now = time.monotonic()
        replies: list[Reply]
        if m.kind == "REQUEST_LIST":
            replies = mp.request_list(m.mission_type)
        elif m.kind in ("REQUEST_INT", "REQUEST"):
            replies = mp.request_item(m.mission_type, m.seq, m.kind == "REQUEST_INT")
        elif m.kind == "COUNT":
            replies = mp.count(m.mission_type, m.count, (src_sys, src_comp), now)
            self._upload_link = link
        elif m.kind == "ITEM":
            assert m.item is not None
            replies = mp.item(m.item, now)
        elif m.kind == "CLEAR_ALL":
            replies = mp.clear(m.mission_type)
        elif m.kind == "SET_CURRENT":
            replies = mp.set_current(m.seq)
        else:  # the client's ACK of a download: nothing to do
            replies = []
        for r in replies:
            self._reply(r, link, (src_sys, src_comp))

    def _reply(self, r: Reply, link: Link | None = None,
               to: tuple[int, int] | None = None) -> None:
        link = link or self._upload_link or self.links[0]
        tsys, tcomp = to or self.vehicle.mission.partner
        if r.kind == "CURRENT":
            self.vehicle.send_mission_current()
            return
        link.send(encode_mission(r, tsys, tcomp))

    def tick(self) -> None:
        """MISSION_CURRENT once a second (PX4 streams it), retries of an upload."""
        self.vehicle.send_mission_current()
        self.retries()

    def retries(self) -> None:
        """What an upload that has stalled asks again."""
        for r in self.vehicle.mission.tick(time.monotonic()):
            self._reply(r)
