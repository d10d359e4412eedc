"""The generated structures against the checked-in contract (shared/msg/contract.json)."""

import ctypes
import json
import unittest
from pathlib import Path

from vantage_stage import messages as m

CONTRACT = json.loads((Path(__file__).resolve().parents[2] / "shared/msg/contract.json").read_text())


class MessagesFollowTheContract(unittest.TestCase):
    def test_every_type_has_the_contract_s_size_alignment_offsets_and_type_name(self):
        for t in CONTRACT["types"]:
            cls = getattr(m, t["name"])
            self.assertEqual((ctypes.sizeof(cls), ctypes.alignment(cls)), (t["size"], t["alignment"]), t["name"])
            self.assertEqual(cls.type_name(), t["type_name"])
            for f in t["fields"]:
                self.assertEqual(getattr(cls, f["name"]).offset, f["offset"], f"{t['name']}.{f['name']}")
                self.assertEqual(getattr(cls, f["name"]).size, f["size"], f"{t['name']}.{f['name']}")

    def test_every_service_has_the_contract_s_settings(self):
        for s in CONTRACT["services"]:
            svc = getattr(m, s["constant"])
            self.assertEqual(svc.name, s["name"])
            expected = (s["subscriber_buffer"], s["max_borrowed"], s["history"], s["max_subscribers"])
            self.assertEqual((svc.subscriber_buffer, svc.max_borrowed, svc.history, svc.max_subscribers), expected)
            self.assertEqual((svc.max_publishers, svc.max_nodes), (s["max_publishers"], s["max_nodes"]))
            if s["type_variant"] == "dynamic":
                self.assertIsNone(svc.message)
            else:
                self.assertEqual(svc.message.type_name(), s["type_name"])

    def test_codes_and_constants_are_the_contract_s(self):
        for v in CONTRACT["vocabularies"]:
            enum = getattr(m, "".join(p[:1].upper() + p[1:] for p in v["name"].split("_")))
            self.assertEqual({c["name"].upper(): c["value"] for c in v["values"]}, {e.name: e.value for e in enum})
        for c in CONTRACT["constants"]:
            self.assertEqual(getattr(m, c["name"]), c["value"])

    def test_a_structure_round_trips_through_its_bytes(self):
        scan = m.LaserScan()
        scan.header.tick, scan.n_beams = 7, 3
        scan.ranges_m[:3] = [1.0, 2.5, 4.0]
        copy = m.LaserScan.from_buffer_copy(bytes(scan))
        self.assertEqual((copy.header.tick, copy.n_beams, list(copy.ranges_m[:3])), (7, 3, [1.0, 2.5, 4.0]))


if __name__ == "__main__":
    unittest.main()
