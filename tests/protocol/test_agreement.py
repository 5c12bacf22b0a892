"""Everything that exists on both sides of the protocol is checked against its one source:
error codes (firmware headers vs the dialect's MEC_ERROR), the segment layout (mec_traj.h vs
MEC_TRAJ_SEGMENT vs the CAN frames), limits (mec_traj.h vs the DBC), the MAVLink dialect vs its
CAN twin, message ids vs common.xml, and the protocol hash of C vs Python."""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import pymavlink
import pytest

from proto_support import ROOT
from mecanum.link import definitions, limits, records
from mecanum.link.can import SEGMENT_PARTS
from mecanum.link.mavlink import dialect_enum, dialect_messages, message_fields

CORE_INC = ROOT / "firmware" / "core" / "include" / "mecanum"
_SIZES = {"uint8_t": (8, False), "int8_t": (8, True), "uint16_t": (16, False), "int16_t": (16, True),
          "uint32_t": (32, False), "int32_t": (32, True), "uint64_t": (64, False), "int64_t": (64, True)}


def _c_enum_values(path: Path, prefix: str) -> dict[str, int]:
    text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
    out = {}
    for m in re.finditer(rf"\b({prefix}\w*)\s*=\s*(-?(?:0x[0-9A-Fa-f]+|\d+))", text):
        out[m.group(1)] = int(m.group(2), 0)
    return out


def test_error_codes_agree_with_the_firmware_headers():
    c_codes = {}
    for header in ("mec_status.h", "mec_upload.h"):
        c_codes.update(_c_enum_values(CORE_INC / header, "MEC_ERR_"))
    c_codes["MEC_ERR_OK"] = _c_enum_values(CORE_INC / "mec_status.h", "MEC_OK")["MEC_OK"]
    xml = {name.replace("MEC_ERROR_", "MEC_ERR_"): v
           for name, (v, _) in definitions.dialect_enums()["MEC_ERROR"].items()}
    assert len(c_codes) > 30
    assert {k: -v for k, v in c_codes.items()} == xml


def test_upload_result_values_agree():
    c = _c_enum_values(CORE_INC / "mec_upload.h", "MEC_UPLOAD_")
    xml = definitions.dialect_enums()["MEC_UPLOAD_RESULT"]
    assert c["MEC_UPLOAD_ACCEPTED"] == xml["MEC_UPLOAD_RESULT_ACCEPTED"][0]
    assert c["MEC_UPLOAD_REJECTED"] == xml["MEC_UPLOAD_RESULT_REJECTED"][0]
    assert c["MEC_UPLOAD_DETAIL_NONE"] == 0xFFFF
    assert c["MEC_UPLOAD_RECORD_BYTES"] == records.RECORD_BYTES


def test_every_enum_entry_has_a_sentence():
    for enum, entries in definitions.dialect_enums().items():
        for name, (_, sentence) in entries.items():
            assert name.startswith(enum + "_"), name
            assert len(sentence.split()) >= 1 and sentence[0].isupper() and sentence.endswith("."), name
    assert definitions.describe_error(-702).startswith("MEC_ERROR_PROTO_CRC: The CRC-32")


def test_message_ids_are_in_the_dialect_range_and_do_not_collide():
    defs = Path(pymavlink.__file__).parent / "dialects" / "v20"
    taken = set()
    for f in ("common.xml", "standard.xml", "minimal.xml"):
        taken |= {int(m.get("id")) for m in ET.parse(defs / f).getroot().iter("message")}
    ours = set(dialect_messages().values())
    assert len(ours) == len(dialect_messages())
    assert all(44000 <= i <= 44099 for i in ours)
    assert not ours & taken


def test_segment_layout_agrees_with_mec_traj_h(echo):
    lines = echo(["L"])
    assert lines[-1] == "L end"
    seg = {}
    mav = {}
    for line in lines[:-1]:
        _, which, field, off, size = line.split()
        (seg if which == "seg" else mav)[field] = (int(off), int(size))
    assert seg.pop("sizeof")[0] == records.RECORD_BYTES == 40
    assert list(seg) == list(records.RECORD_FIELDS)
    # mec_traj.h: fields in this order, four bytes each, no padding
    assert [seg[f] for f in records.RECORD_FIELDS] == [(4 * i, 4) for i in range(10)]
    # the generated MAVLink struct starts with the same 40 bytes (mavgen sorts by size, stably)
    assert mav == seg
    fields = [(n, t) for n, t, _ in message_fields("MEC_TRAJ_SEGMENT")]
    assert [n for n, _ in fields if n in seg] == list(records.RECORD_FIELDS)
    assert dict(fields)["duration_us"] == "uint32_t"
    assert all(dict(fields)[f] == "int32_t" for f in records.RECORD_FIELDS[1:])
    # the six CAN frames carry exactly the record, plus seq and check
    can_fields = [s.name for p in SEGMENT_PARTS for s in limits.dbc().get_message_by_name(p).signals]
    assert sorted(can_fields) == sorted(list(records.RECORD_FIELDS) + ["seq", "check"])


def test_segment_limits_agree_with_mec_traj_h():
    lim = _c_enum_values(CORE_INC / "mec_traj.h", "MEC_TRAJ_")
    sym = {"x_um": lim["MEC_TRAJ_POS_MAX_UM"], "y_um": lim["MEC_TRAJ_POS_MAX_UM"],
           "vx_um_s": lim["MEC_TRAJ_VEL_MAX_UM_S"], "vy_um_s": lim["MEC_TRAJ_VEL_MAX_UM_S"],
           "omega_urad_s": lim["MEC_TRAJ_OMEGA_MAX_URAD_S"],
           "ax_um_s2": lim["MEC_TRAJ_ACC_MAX_UM_S2"], "ay_um_s2": lim["MEC_TRAJ_ACC_MAX_UM_S2"],
           "alpha_urad_s2": lim["MEC_TRAJ_ALPHA_MAX_URAD_S2"]}
    for field, m in sym.items():
        assert limits.signal_range("MEC_TRAJ_SEGMENT", field) == (-m, m), field
    # duration: 0 (the start record) up to the segment maximum
    assert limits.signal_range("MEC_TRAJ_SEGMENT", "duration_us") == (0, lim["MEC_TRAJ_DURATION_MAX_US"])
    assert limits.signal_range("MEC_TRAJ_SEGMENT", "psi_urad") == (-(1 << 31), (1 << 31) - 1)


def test_mavlink_and_can_define_the_same_messages():
    db = limits.dbc()
    xml = {n: (i, message_fields(n)) for n, i in dialect_messages().items()}
    can_names = {m.name for m in db.messages if m.name not in SEGMENT_PARTS}
    # The plant link exists only between the QEMU image and its host-side plant, over serial
    # (the emulated chip has no CAN controller).
    serial_only = {"MEC_PLANT_COUNTS", "MEC_PLANT_DRIVE"}
    assert can_names == set(xml) - {"MEC_TRAJ_SEGMENT"} - serial_only
    enums = definitions.dialect_enums()
    for m in db.messages:
        assert m.is_extended_frame and m.frame_id & 0x7F == 0, m.name
        if m.name in SEGMENT_PARTS:
            continue
        fields = {n: (t, e) for n, t, e in xml[m.name][1] if n not in ("target_system", "target_component")}
        assert {s.name for s in m.signals} == set(fields), m.name
        units = {f.get("name"): f.get("units") for msg in ET.parse(definitions.xml_path()).getroot().iter("message")
                 if msg.get("name") == m.name for f in msg.iter("field")}
        for s in m.signals:
            t, enum = fields[s.name]
            assert (s.length, s.is_signed) == _SIZES[t], (m.name, s.name)
            assert s.byte_order == "little_endian" and s.scale == 1 and s.offset == 0
            assert (s.unit or None) == units[s.name], (m.name, s.name)
            if enum and enum != "MEC_FAULT":
                assert dict(s.choices or {}) == {v: n for n, (v, _) in enums[enum].items()}, (m.name, s.name)
        # host-to-robot messages are the ones MAVLink addresses to a target
        targeted = "target_system" in {n for n, _, _ in xml[m.name][1]}
        assert m.senders == (["HOST"] if targeted else ["ROBOT"]), m.name


def test_c_and_python_protocol_hash_agree(echo):
    (line,) = echo(["H"])
    _, h32, full = line.split()
    assert full == definitions.protocol_hash()
    assert int(h32, 16) == definitions.protocol_hash32()


def test_hash_covers_the_wire_and_ignores_descriptions(tmp_path):
    xml = tmp_path / "mecanum.xml"
    dbc = tmp_path / "mecanum.dbc"
    shutil.copy(definitions.xml_path(), xml)
    shutil.copy(definitions.dbc_path(), dbc)
    base = definitions.protocol_hash(xml, dbc)
    assert base == definitions.protocol_hash()
    text = xml.read_text()
    xml.write_text(text.replace("World x at the segment end.", "World x coordinate at the end."))
    assert definitions.protocol_hash(xml, dbc) == base
    xml.write_text(text.replace('type="int16_t" name="vx_mm_s"', 'type="int32_t" name="vx_mm_s"', 1))
    assert definitions.protocol_hash(xml, dbc) != base
    xml.write_text(text)
    dbc.write_text(dbc.read_text().replace("[1|4]", "[1|5]", 1))
    assert definitions.protocol_hash(xml, dbc) != base


def test_board_ids_are_the_protocols():
    """The image header's board ids (host mecanum.image, firmware board.h, checked at compile time
    in main_app.c) are the MEC_BOARD values MEC_IDENTITY reports; SITL is the one without an
    image."""
    import mecanum.image as mi

    boards = {v: n for n, (v, _) in definitions.dialect_enums()["MEC_BOARD"].items()}
    assert boards[0] == "MEC_BOARD_SITL"
    assert set(mi.BOARD_IDS) == set(boards) - {0}
    for v, name in mi.BOARD_IDS.items():  # "stm32f405-robot" is MEC_BOARD_STM32F405_ROBOT
        assert name == boards[v].removeprefix("MEC_BOARD_").lower().replace("_", "-"), (v, name)


def test_dialect_enum_is_the_xml_enum_without_the_sentinel():
    xml = ROOT / "shared" / "protocol" / "mecanum.xml"
    entries = {e.get("name"): int(e.get("value"))
               for en in ET.parse(xml).getroot().iter("enum") if en.get("name") == "MEC_MODE"
               for e in en.iter("entry")}
    assert len(entries) >= 3
    assert dialect_enum("MEC_MODE") == entries
    assert dialect_enum("MEC_NO_SUCH_ENUM") == {}
