#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
"""Writes the seed corpus of the fuzz targets (tests/fuzz/corpus/<target>/). Deterministic:
run again after changing the config or the CAN fuzz program format, and commit the result.
Seeds are small valid inputs of every kind plus near misses; the fuzzer finds the rest."""
import json
import os
import re
import shutil
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
CORPUS = os.path.join(HERE, "corpus")


def out(target, name, data):
    d = os.path.join(CORPUS, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


# ---- fuzz_can_frames ---------------------------------------------------------------------
# Program format: see fuzz_can_frames.cpp. Frame: [id lo][id hi 3 bits | flags << 3][len][data]
RTR, ERR, FD, BRS, ESI = 1, 2, 4, 8, 16
CYCLE, SEND, ERRF, DIRECT, TARGET, RESET, BUSOFF, JUMP = range(8)


def frame(cob, data=b"", flags=0):
    return bytes([cob & 0xFF, ((cob >> 8) & 7) | (flags << 3), len(data)]) + bytes(data)


def op(code, arg=0):
    return bytes([(code & 7) | (arg << 3)])


def prog(setup, *parts):
    return bytes([setup]) + b"".join(parts)


cyc = lambda n=1: op(CYCLE) * n
F, S, UP, FDB = 1, 2, 4, 8  # setup bits: master filters, drive filters, start-up, FD buses


def can_corpus():
    up = F | S | UP
    sdo_upload_resp = bytes([0x43, 0x18, 0x10, 0x01, 0x4B, 0x50, 0, 0])
    sdo_abort = bytes([0x80, 0x18, 0x10, 0x01, 0x00, 0x00, 0x02, 0x06])
    seeds = {
        "idle": prog(0, cyc(4)),
        "startup-enable": prog(up, cyc(8)),
        "startup-nofilters": prog(UP, cyc(8)),
        "nmt-start-all": prog(0, op(SEND, 0), frame(0x000, b"\x01\x00"), cyc(3)),
        "nmt-reset-node": prog(up, op(SEND, 0), frame(0x000, b"\x81\x01"), cyc(5)),
        "nmt-stop-bad": prog(up, op(SEND, 1), frame(0x000, b"\x02\x80"), cyc(3)),
        "sync": prog(up, op(SEND, 0), frame(0x080), cyc(2)),
        "sync-counter": prog(up, op(SEND, 0), frame(0x080, b"\x05"), op(SEND, 0), frame(0x080, b"\x00"), cyc(2)),
        "emcy": prog(up, op(SEND, 0), frame(0x081, b"\x10\x23\x03\x00\x00\x00\x00\x00"), cyc(2), op(RESET, 0), cyc(3)),
        "emcy-short": prog(up, op(SEND, 1), frame(0x083, b"\x00\x10\x01"), cyc(2)),
        "heartbeat": prog(up, op(SEND, 0), frame(0x701, b"\x05"), cyc(2)),
        "heartbeat-bootup": prog(up, op(SEND, 2), frame(0x705, b"\x00"), cyc(2), op(RESET, 4), cyc(3)),
        "heartbeat-toggle": prog(up, op(SEND, 0), frame(0x702, b"\x85"), cyc(2)),
        "tpdo-position": prog(up, op(SEND, 0), frame(0x181, b"\x10\x27\x00\x00"), cyc(2)),
        "tpdo-short": prog(up, op(SEND, 0), frame(0x182, b"\x10\x27\x00"), cyc(2)),
        "tpdo-late": prog(up, cyc(1), op(SEND, 1), frame(0x183, b"\x01\x02\x03\x04"), op(JUMP), b"\x00\x00"),
        "status-tpdo-fault": prog(up, op(SEND, 0), frame(0x281, b"\x08\x02"), cyc(3), op(RESET, 0), cyc(4)),
        "status-tpdo-unknown": prog(up, op(SEND, 2), frame(0x286, b"\xFF\xFF"), cyc(2)),
        "sdo-response": prog(F | S, op(SEND, 0), frame(0x581, sdo_upload_resp), cyc(2)),
        "sdo-abort-startup": prog(F | S, op(CYCLE), op(SEND, 0), frame(0x581, sdo_abort), cyc(4)),
        "sdo-segmented": prog(F | S, op(SEND, 0), frame(0x581, b"\x41\x18\x10\x01\x10\x00\x00\x00"), cyc(3)),
        "sdo-request-to-drive": prog(up, op(SEND, 0), frame(0x601, b"\x40\x41\x60\x00\x00\x00\x00\x00"), cyc(2)),
        "sdo-download-controlword": prog(up, op(SEND, 0), frame(0x601, b"\x2B\x40\x60\x00\x0F\x00\x00\x00"), cyc(2)),
        "sdo-download-mode-bad": prog(up, op(SEND, 1), frame(0x603, b"\x2F\x60\x60\x00\x07\x00\x00\x00"), cyc(2)),
        "sdo-request-short": prog(up, op(DIRECT, 0), frame(0x601, b"\x40\x41"), cyc(1)),
        "rpdo-current": prog(up, op(SEND, 0), frame(0x201, b"\x10\x27\xF0\xD8"), cyc(3)),
        "rpdo-wrong-length": prog(up, op(DIRECT, 1), frame(0x201, b"\x10\x27"), cyc(2)),
        "controlword": prog(up, op(SEND, 0), frame(0x301, b"\x02\x00"), cyc(3), op(DIRECT, 0), frame(0x301, b"\x80\x00"), cyc(2)),
        "rtr": prog(up, op(SEND, 0), frame(0x181, b"", RTR), cyc(2)),
        "extended-id": prog(up, op(SEND, 0), bytes([0x81, (ESI << 3) | 1]) + b"\x34\x12" + b"\x04\x01\x02\x03\x04", cyc(2)),
        "fd-tpdo": prog(up | FDB, op(SEND, 0), frame(0x181, bytes(12), FD | BRS), cyc(2)),
        "fd-direct": prog(up, op(DIRECT, 2), frame(0x203, bytes(range(64)), FD), cyc(1)),
        "classical-too-long": prog(up, op(DIRECT, 3), frame(0x080, bytes(9)), op(SEND, 0), frame(0x080, bytes(9)), cyc(1)),
        "error-bus-off": prog(up, op(ERRF, 0), frame(0x040, bytes(8)), cyc(3)),
        "error-passive": prog(up, op(ERRF, 1), frame(0x204, b"\x00\x30\x00\x00\x00\x00\x80\x80"), cyc(2)),
        "error-lost-arb": prog(up, op(ERRF, 2), frame(0x002, b"\x07" + bytes(7)), cyc(2)),
        "bus-off-toggle": prog(up, op(BUSOFF, 0), cyc(3), op(BUSOFF, 0), cyc(3)),
        "time-jump": prog(up, op(JUMP), b"\x10\x27", cyc(3)),
        "targets": prog(up, op(TARGET, 4), cyc(3), op(TARGET, 0), cyc(3), op(TARGET, 3), cyc(3)),
        "flood": prog(up, *([op(SEND, 0) + frame(0x181, b"\x01\x00\x00\x00")] * 40), cyc(2)),
    }
    for name, data in seeds.items():
        out("fuzz_can_frames", name, data)


# ---- fuzz_config ---------------------------------------------------------------------------
def strip_comments(text):
    lines = []
    for line in text.splitlines():
        line = re.sub(r"\s+#.*$", "", line)
        if line.strip().startswith("#") or not line.strip():
            continue
        lines.append(line)
    return "\n".join(lines) + "\n"


def config_corpus():
    with open(os.path.join(ROOT, "config", "palida.yaml")) as f:
        full = f.read()
    small = strip_comments(full)
    faults = ("plant:\n  faults:\n    - {at: 1.5, kind: drive_fault, drive: 3, value: 0x2310}\n"
              "    - {at: 0.8, kind: silence, drive: 2}\n    - {at: 2.0, kind: clear, drive: 2, value: silence}\n")
    can_fd = ("can:\n  buses:\n    - name: a\n      fd: true\n      data_bitrate: 5000000\n  drives:\n"
              "    - node_id: 10\n      bus: a\n      current_unit: per_mille\n      rated_current: 8.0\n"
              "      identity: {vendor_id: 0x9A, product_code: 0x1234}\n"
              "      tpdo: {cob_id: 0x190, mapping: [{index: 0x6064, bits: 32}, {index: 0x6041, bits: 16}]}\n")
    can_dummy = ("can:\n  buses:\n    - name: solo\n  drives:\n    - node_id: 1\n      bus: solo\n"
                 "      rpdo: {cob_id: 0x201, mapping: [{dummy: 16}, {index: 0x2071, bits: 16}]}\n")
    can_idx = small.index("can:\n")
    seeds = {
        "palida.yaml": full,
        "palida-nocomments.yaml": small,
        "no-optional-sections.yaml": small[: small.index("plant:\n")],
        "faults.yaml": small.replace("plant:\n", faults, 1),
        "can-fd.yaml": small[:can_idx] + can_fd,
        "can-dummy.yaml": small[:can_idx] + can_dummy,
        "rate-out-of-range.yaml": small.replace("rate_hz: 2000", "rate_hz: 1e9"),
        "nan.yaml": small.replace("mass: 12.0", "mass: .nan"),
        "inf.yaml": small.replace("force_constant: 100.0", "force_constant: -.inf"),
        "wrong-type.yaml": small.replace("home_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]", "home_pose: {x: 1}"),
        "short-list.yaml": small.replace("home_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]", "home_pose: [0.0, 0.8]"),
        "unreachable-home.yaml": small.replace("home_pose: [0.0, 0.0, 0.8,", "home_pose: [0.0, 0.0, 3.0,"),
        "unknown-key.yaml": small.replace("gravity:", "gravitation:"),
        "duplicate-key.yaml": small.replace("  gravity: [0.0, 0.0, -9.81]", "  gravity: [0.0, 0.0, -9.81]\n  gravity: [0, 0, 1]"),
        "bad-mode.yaml": small.replace("mode: decoupled", "mode: fastest"),
        "anchor-alias.yaml": small.replace("  friction_estimate:\n    coulomb: 15.0\n    viscous: 40.0\n",
                                           "  friction_estimate: &f\n    coulomb: 15.0\n    viscous: 40.0\n"),
        "tab-indent.yaml": small.replace("  geometry:", "\tgeometry:", 1),
        "hex-and-octal.yaml": small.replace("substeps: 4", "substeps: 0x04").replace("rate_hz: 2000", "rate_hz: 0o3720"),
        "huge-int.yaml": small.replace("substeps: 4", "substeps: 99999999999999999999999"),
        "empty.yaml": "",
        "null.yaml": "~\n",
        "scalar.yaml": "machine\n",
        "list.yaml": "- machine\n- control\n",
        "flow.yaml": "{machine: {geometry: {home_pose: [0, 0, 0.8, 0, 0, 0]}}, control: {rate_hz: 2000}}\n",
        "multi-doc.yaml": small + "---\n" + small,
        "unterminated.yaml": "machine: {geometry: [1, 2\n",
        "binary-tag.yaml": "machine: !!binary AAEC\n",
        "nested-deep.yaml": "a: " + "[" * 64 + "]" * 64 + "\n",
    }
    for name, text in seeds.items():
        out("fuzz_config", name, text)


# ---- fuzz_request --------------------------------------------------------------------------
def request_corpus():
    seeds = {
        "status": '{"cmd":"status"}',
        "status-id-int": '{"cmd":"status","id":7}',
        "status-id-str": '{"cmd":"status","id":"abc"}',
        "status-id-null": '{"id":null,"cmd":"status"}',
        "enable": '{"cmd":"enable"}',
        "disable": '{"cmd":"disable"}',
        "home": '{"cmd":"home","id":-3}',
        "stop": '{"cmd":"stop"}',
        "stats": '{"cmd":"stats"}',
        "reload": '{"cmd":"reload"}',
        "move": '{"cmd":"move","pose":[0.01,-0.02,0.8,0.1,-0.1,3.14159],"speed_scale":0.5}',
        "move-default-scale": '{"cmd":"move","pose":[0,0,0.8,0,0,0]}',
        "move-exp": '{"cmd":"move","pose":[1e-3,-2.5E-2,8e-1,0,0,-0.0]}',
        "run-benchmark": '{"cmd":"run","trajectory":"benchmark"}',
        "run-file": '{"cmd":"run","file":"/tmp/traj.csv","id":"r1"}',
        "mode": '{"cmd":"mode","mode":"decoupled"}',
        "record-start": '{"cmd":"record","action":"start","file":"/var/lib/pkmd/rec.csv"}',
        "record-stop": '{"cmd":"record","action":"stop"}',
        "crlf": '  {"cmd":"status"}\r',
        "unicode": '{"cmd":"run","file":"/tmp/\\u00e9t\\u00e9.csv","id":"\\ud83d\\ude00"}',
        # near misses
        "unknown-cmd": '{"cmd":"explode"}',
        "unknown-key": '{"cmd":"status","force":true}',
        "duplicate-key": '{"cmd":"status","cmd":"enable"}',
        "move-5": '{"cmd":"move","pose":[0,0,0.8,0,0]}',
        "move-mm": '{"cmd":"move","pose":[0,0,800,0,0,0]}',
        "move-scale-0": '{"cmd":"move","pose":[0,0,0.8,0,0,0],"speed_scale":0}',
        "run-both": '{"cmd":"run","trajectory":"benchmark","file":"/a.csv"}',
        "run-relative": '{"cmd":"run","file":"a.csv"}',
        "nul-in-path": '{"cmd":"run","file":"/a\\u0000b"}',
        "deep": '{"cmd":"status","x":' + "[" * 12 + "]" * 12 + "}",
        "id-float": '{"cmd":"status","id":1.5}',
        "id-object": '{"cmd":"status","id":{"a":1}}',
        "not-object": '["status"]',
        "truncated": '{"cmd":"sta',
        "empty": "",
        "invalid-utf8": b'{"cmd":"\xff\xfe"}',
        "raw-nul": b'{"cmd":"status"}\x00',
        "big-id": '{"cmd":"status","id":18446744073709551615}',
        "negative-big-id": '{"cmd":"status","id":-9223372036854775808}',
    }
    for name, text in seeds.items():
        out("fuzz_request", name, text)


if __name__ == "__main__":
    shutil.rmtree(CORPUS, ignore_errors=True)
    can_corpus()
    config_corpus()
    request_corpus()
    for t in sorted(os.listdir(CORPUS)):
        print(t, len(os.listdir(os.path.join(CORPUS, t))))
