"""Bad files of every kind a verb reads: terrain, damper params (auto and passive), sweep spec,
scenario, dyno CSV, ride log, Sufni SST and measured CSV, each as UTF-16, Latin-1, binary, empty,
huge, truncated, with a NUL byte, nested past reason, a folder, a device, a missing path or a
symlink loop. The oracle: exit 1 and one line naming the file (or, for a file that is still valid,
such as UTF-8 with a byte-order mark or CRLF line ends, the verb runs), and no file changed."""

from __future__ import annotations

import pathlib
import struct

import numpy as np
import pytest

from faults_oracle import Expect, attempt
from forksim import resources
from forksim.damper.params import BIKE, dump_params

CLS = "bad files"
HUGE_BYTES = 17 * 1024 * 1024     # past the 16 MiB a text input may have (forksim.schema.MAX_TEXT_BYTES)


def _terrain() -> str:
    return resources.preset_path("terrains", "square-edges").read_text(encoding="utf-8")


def _scenario() -> str:
    return resources.preset_path("scenarios", "edge-5cm-3ms").read_text(encoding="utf-8")


def _sweep() -> str:
    return ('[sweep]\nname = "tiny"\nevaluator = "dyno"\n[base]\n"damper.spec" = "linear"\n'
            '[parameters]\n"damper.damping_n_s_m" = { values = [400.0, 800.0] }\n')


def _dyno() -> str:
    return "velocity_m_s,force_n\n-1.0,-450\n-0.3,-200\n0.2,150\n0.6,300\n1.2,500\n"


def _measured_csv() -> str:
    return "time_s,travel_mm\n" + "".join(f"{k * 0.001:.3f},{30 + 5 * np.sin(k / 20):.3f}\n" for k in range(2000))


def _sst() -> bytes:
    counts = (1000 + 200 * np.sin(np.arange(2000) / 20)).astype("<u2")
    pairs = np.stack([counts, np.full(2000, 0xFFFF, "<u2")], axis=1)
    return struct.pack("<3sBHHq", b"SST", 3, 1000, 0, 0) + pairs.astype("<u2").tobytes()


def _latin1(text: str) -> bytes:
    return ("# r\xe9glage du caf\xe9\n" + text).encode("latin-1")


def _truncate_text(text: str) -> bytes:
    raw = text.encode()
    return raw[: len(raw) // 2 + 7]


def _huge(text: str) -> bytes:
    pad = b"# padding, a file that is far too big for a configuration\n"
    return text.encode() + pad * (HUGE_BYTES // len(pad) + 1)


def _deep(_text: str) -> bytes:
    return b"a = " + b"[" * 50_000 + b"]" * 50_000 + b"\n"


def _nul(text: str) -> bytes:
    raw = text.encode()
    return raw[:20] + b"\x00" + raw[20:]


def _binary(_text: str) -> bytes:
    rng = np.random.default_rng(7)
    return b"\x89PNG\r\n\x1a\n" + rng.integers(0, 256, 3000, dtype=np.uint8).tobytes()


#: (variant, bytes from the valid text, still valid?)
TEXT_VARIANTS = [
    ("utf16", lambda t: t.encode("utf-16"), False),
    ("utf16-be-no-bom", lambda t: t.encode("utf-16-be"), False),
    ("latin1", _latin1, False),
    ("binary", _binary, False),
    ("empty", lambda t: b"", False),
    ("huge", _huge, False),
    ("truncated", _truncate_text, False),
    ("nul-byte", _nul, False),
    ("utf8-bom", lambda t: b"\xef\xbb\xbf" + t.encode(), True),
    ("crlf", lambda t: t.replace("\n", "\r\n").encode(), True),
]
TOML_ONLY = [("nested-50000-deep", _deep, False)]
PATH_VARIANTS = ("folder", "missing", "symlink-loop", "dev-null", "dev-zero")


def _kinds():
    """(kind, file name, valid text, argv with {} for the path, needle, truncated-is-valid)."""
    return [
        ("terrain", "course.toml", _terrain, ["terrain", "{}"], True),
        ("terrain via ride", "course.toml", _terrain, ["ride", "--terrain", "{}", "--no-log", "--duration-s", "0.2",
                                                      "--no-progress"], True),
        ("params", "p.toml", lambda: dump_params(BIKE), ["params", "--set", "{}"], False),
        ("params via paper", "p.toml", lambda: dump_params(BIKE), ["paper", "--params", "{}", "--cycles", "0.1",
                                                                   "--out", "paper"], False),
        ("params via ride, default log name", "p.toml", lambda: dump_params(BIKE),
         ["ride", "--params", "{}", "--duration-s", "0.2", "--no-progress"], False),
        ("passive params", "lin.toml", lambda: "# a linear fork, 1200 N s/m\ndamping_n_s_m = 1200.0\n",
         ["ride", "--fork", "linear", "--params", "{}", "--no-log", "--duration-s", "0.2", "--no-progress"], False),
        ("sweep spec", "spec.toml", _sweep, ["sweep", "{}", "--dry-run", "--out", "sw"], False),
        ("scenario", "scen.toml", _scenario, ["compare", "--scenario", "{}", "--damper", "linear", "--seeds", "1",
                                              "--no-dyno", "--out", "cmp"], False),
        ("dyno CSV", "dyno.csv", _dyno, ["calibrate", "--dyno", "{}", "--out", "fit.toml"], False),
    ]


CASES = []
for kind, fname, valid, argv, _ in _kinds():
    variants = TEXT_VARIANTS + (TOML_ONLY if fname.endswith(".toml") else [])
    for variant, make, still_valid in variants:
        if still_valid and kind in ("scenario", "dyno CSV", "sweep spec", "params via paper",
                                    "params via ride, default log name"):
            continue  # a valid file would start real work: the cheap verbs show it is read
        CASES.append((f"{kind}: {variant}", kind, fname, valid, argv, variant, make, still_valid))
    for variant in PATH_VARIANTS:
        CASES.append((f"{kind}: {variant}", kind, fname, valid, argv, variant, None, False))


def _place(work: pathlib.Path, fname: str, variant: str, data: bytes | None) -> str:
    p = work / fname
    if variant == "folder":
        p.mkdir()
    elif variant == "missing":
        pass
    elif variant == "symlink-loop":
        p.symlink_to(p)
    elif variant in ("dev-null", "dev-zero"):
        return "/" + variant.replace("-", "/")
    else:
        p.write_bytes(data)
    return fname


@pytest.mark.parametrize("name,kind,fname,valid,argv,variant,make,still_valid", CASES, ids=[c[0] for c in CASES])
def test_a_bad_input_file_is_one_line_naming_it(tmp_path, capfd, name, kind, fname, valid, argv, variant, make,
                                                still_valid):
    text = valid()
    if variant == "truncated" and kind.startswith("terrain"):
        text = text[: text.index("[[features]]", text.index("[[features]]") + 1) + 12]   # cut inside a table
    shown = _place(tmp_path, fname, variant, make(text) if make else None)
    args = [a.replace("{}", shown) for a in argv]
    if still_valid or (variant in ("empty", "dev-null") and kind == "passive params"):  # no keys: the defaults
        expect = Expect(0, stderr_lines=0)
    elif variant == "truncated" and kind == "dyno CSV":
        expect = Expect(1, ("the fit",))  # cut between rows, the file is a shorter curve: the fit says so
    else:
        expect = Expect(1, (shown,))
    attempt(CLS, name, args, capfd, tmp_path, expect)
    for out in ("paper", "sw", "cmp", "fit.toml"):
        assert still_valid or not (tmp_path / out).exists() or not any((tmp_path / out).rglob("*.*")), out


# ---- logs -------------------------------------------------------------------------------------------

def _other_mcap() -> bytes:
    """A valid MCAP written by another program: no forksim metadata, an unrelated channel."""
    import io

    from mcap.writer import Writer

    buf = io.BytesIO()
    w = Writer(buf)
    w.start(profile="", library="someone else")
    sid = w.register_schema(name="x", encoding="jsonschema", data=b"{}")
    cid = w.register_channel(topic="/gps", message_encoding="json", schema_id=sid)
    for k in range(10):
        w.add_message(channel_id=cid, log_time=k, publish_time=k, data=b"{}")
    w.finish()
    return buf.getvalue()


LOG_VARIANTS = {
    "empty": lambda log: b"",
    "text": lambda log: b"this is not a log\n",
    "utf16 text": lambda log: "ride = 1\n".encode("utf-16"),
    "binary": lambda log: _binary(""),
    "magic only": lambda log: b"\x89MCAP0\r\n",
    "half": lambda log: log[: len(log) // 2],
    "no footer": lambda log: log[:-30],
    "zeros after magic": lambda log: log[:8] + bytes(len(log) - 8),
    "huge zeros": lambda log: bytes(HUGE_BYTES),
    "another program's MCAP": lambda log: _other_mcap(),
    "format version 9": lambda log: log.replace(b'"format_version"', b'"format_versioX"', 1)
    if b'"format_version"' in log else log.replace(b"format_version", b"format_versioX", 1),
}
LOG_VERBS = {
    "replay": ["replay", "{}"],
    "replay --verify": ["replay", "{}", "--verify", "--no-progress"],
    "export sufni": ["export", "sufni", "{}", "-o", "out.SST"],
    "recover": ["recover", "{}", "-o", "fixed.mcap"],
    "replay --foxglove-layout": ["replay", "{}", "--foxglove-layout", "layout.json"],
}
LOG_CASES = [(f"{verb}: {variant}", verb, variant) for verb in LOG_VERBS
             for variant in [*LOG_VARIANTS, *PATH_VARIANTS]]


@pytest.mark.parametrize("name,verb,variant", LOG_CASES, ids=[c[0] for c in LOG_CASES])
def test_a_bad_log_is_one_line_naming_it(tmp_path, capfd, ride_log, name, verb, variant):
    data = None
    if variant in LOG_VARIANTS:
        data = LOG_VARIANTS[variant](ride_log.read_bytes())
    shown = _place(tmp_path, "ride.mcap", variant, data)
    args = [a.replace("{}", shown) for a in LOG_VERBS[verb]]
    if verb == "recover" and variant in ("half", "no footer"):   # what recover is for
        run = attempt(CLS, name, args, capfd, tmp_path, Expect((0, 1), (shown,), good="recovered",
                                                                check=_recovered_prefix(tmp_path, ride_log)))
        assert run.code == 0 or not (tmp_path / "fixed.mcap").exists()
        return
    attempt(CLS, name, args, capfd, tmp_path, Expect(1, (shown,)))
    for out in ("out.SST", "fixed.mcap", "layout.json"):
        assert not (tmp_path / out).exists(), out


def _recovered_prefix(tmp_path, ride_log):
    """A recovered log holds a prefix of the ride's /fork rows, bit for bit."""
    def check(run):
        if run.code != 0:
            return None
        import forksim.log

        whole = forksim.log.read(ride_log).channels["/fork"]
        got = forksim.log.read(tmp_path / "fixed.mcap").channels["/fork"]
        n = got["t_ns"].size
        if n == 0 or any(not np.array_equal(got[k], whole[k][:n]) for k in whole):
            return f"recovered /fork is not a prefix of the ride's ({n} rows)"
        return None
    return check


# ---- measured files for replay --against ---------------------------------------------------------

def _sst_with(**change) -> bytes:
    raw = bytearray(_sst())
    if "magic" in change:
        raw[0:3] = change["magic"]
    if "version" in change:
        raw[3] = change["version"]
    if "rate" in change:
        raw[4:6] = struct.pack("<H", change["rate"])
    return bytes(raw)


MEASURED = [
    ("SST: empty", "m.SST", b"", True),
    ("SST: header only", "m.SST", _sst()[:16], True),
    ("SST: 10 bytes", "m.SST", _sst()[:10], True),
    ("SST: odd length", "m.SST", _sst()[:-1], True),
    ("SST: version 2", "m.SST", _sst_with(version=2), True),
    ("SST: rate 0", "m.SST", _sst_with(rate=0), True),
    ("SST: no front channel", "m.SST", _sst()[:16] + b"\xff\xff\x10\x00" * 200, True),
    ("SST: 4 samples", "m.SST", _sst()[:16 + 16], True),
    ("SST: truncated by 3 bytes", "m.SST", _sst()[:-3], True),
    ("CSV: utf16", "m.csv", _measured_csv().encode("utf-16"), False),
    ("CSV: latin1", "m.csv", _latin1(_measured_csv()), False),
    ("CSV: binary", "m.csv", _binary(""), False),
    ("CSV: empty", "m.csv", b"", False),
    ("CSV: nul byte", "m.csv", _nul(_measured_csv()), False),
    ("CSV: huge", "m.csv", _huge(_measured_csv()), False),
    ("CSV: one column", "m.csv", b"t\n" + b"".join(b"%d\n" % k for k in range(100)), False),
    ("CSV: time decreasing", "m.csv", b"t,x\n" + b"".join(b"%f,1\n" % (1 - k * 0.001) for k in range(100)), False),
    ("CSV: nan travel", "m.csv", b"t,x\n" + b"".join(b"%f,nan\n" % (k * 0.001) for k in range(100)), False),
    ("CSV: a time gap of 11 days", "m.csv",
     b"t,x\n" + b"".join(b"%f,1\n" % (k * 0.001) for k in range(100)) + b"1000000,1\n", False),
    ("CSV: text in the middle", "m.csv", _measured_csv().replace("0.500,", "half,").encode(), False),
]


@pytest.mark.parametrize("name,fname,data,sst", MEASURED, ids=[m[0] for m in MEASURED])
def test_a_bad_measured_file_is_one_line_naming_it(tmp_path, capfd, ride_log, name, fname, data, sst):
    (tmp_path / fname).write_bytes(data)
    argv = ["replay", str(ride_log), "--against", fname, *(["--sensor-length-mm", "125"] if sst else [])]
    attempt(CLS, name, argv, capfd, tmp_path, Expect(1, (fname,)))


def test_a_measured_sst_with_counts_past_the_sensor_says_so(tmp_path, capfd, ride_log):
    """Counts above 4095 are clamped, as Sufni does; the comparison says how many it clamped."""
    raw = bytearray(_sst())
    raw[16:16 + 4 * 100] = b"\x60\xea\xff\xff" * 100           # 60000: no 12-bit sensor reads that
    (tmp_path / "clamped.SST").write_bytes(bytes(raw))
    run = attempt(CLS, "SST: counts past 4095", ["replay", str(ride_log), "--against", "clamped.SST",
                                                 "--sensor-length-mm", "125"], capfd, tmp_path,
                  Expect(0, stderr_lines=1, quiet_ok=True))
    assert "100 of 2000" in run.err and "4095" in run.err and "warning" in run.err
