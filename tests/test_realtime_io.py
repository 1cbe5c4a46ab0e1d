"""The real-time I/O: the JSON-lines protocol for every sensor kind, NMEA 0183 in and out,
URL-like specs, UDP/TCP/file/pipe sources and sinks, the time-ordered merge and the replay."""

from __future__ import annotations

import datetime as dt
import json
import os
import socket
import threading
import time

import numpy as np
import pynmea2
import pytest

from navlab import sensors
from navlab.data import Dataset, Stream, write_dataset
from navlab.io.nmea import read_nmea
from navlab.realtime.inputs import Inputs
from navlab.realtime.net import SpecError, open_sink, open_source, parse_spec
from navlab.realtime.nmea import NmeaDecoder, NmeaWriter, checksum, sentence
from navlab.realtime.protocol import Decoder, Encoder, End, Header, Sample, StreamInfo
from navlab.realtime.replay import open_recording, parse_delay, replay
from navlab.rotations import zyx2R

# --------------------------------------------------------------------------- data


def _value(fs, rng, nan=False):
    if fs.dtype == "i":
        return int(rng.integers(1, 9))
    v = rng.normal(size=fs.shape) * 10.0 ** rng.integers(-8, 7)
    if fs.positive:
        v = np.abs(v) + 1e-3
    if nan and fs.shape:
        v[1] = np.nan
    return float(v) if not fs.shape else v


@pytest.mark.parametrize("kind", list(sensors.kinds()))
def test_every_registered_kind_round_trips_bit_for_bit(kind):
    rng = np.random.default_rng(abs(hash(kind)) % 2**32)
    spec = sensors.get(kind).stream
    enc, dec = Encoder("test"), Decoder()
    for nan in (False, True):
        fields = {f.name: _value(f, rng, nan and f.nan_ok) for f in
                  (*spec.required, *spec.optional)}
        k = sum(int(np.prod(spec.specs[m].shape)) for m in spec.measurement)
        sigma = np.abs(rng.normal(size=k))
        line = enc.sample("s1", kind, 12.345678901234567, fields, sigma=sigma, quality=4)
        assert line.endswith(b"\n") and b"NaN" not in line
        json.loads(line)  # strict JSON: a missing component is null
        got = dec.feed(line)
        assert isinstance(got, Sample), dec.errors
        assert got.t == 12.345678901234567 and got.kind == kind and got.stream == "s1"
        for name, v in fields.items():
            assert np.array_equal(got.values[name], v, equal_nan=True), name
            assert type(got.values[name]) is type(v)
        assert np.array_equal(got.values["sigma"], sigma) and got.values["quality"] == 4
    assert dec.accepted == 2 and not dec.rejected


def test_a_cov_row_and_nan_position_round_trip():
    enc, dec = Encoder(), Decoder()
    C = np.array([[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 4.0]]) / 3.0
    got = dec.feed(enc.sample("gnss", "gnss_position", 1.0, {"p_ES_E": [np.nan] * 3}, cov=C,
                              quality=0))
    assert np.isnan(got.values["p_ES_E"]).all() and np.array_equal(got.values["cov"], C)


BAD_LINES = [
    (b"not json", "not JSON"),
    (b"[1, 2]", "not an object"),
    (b'{"type": "bogus"}', "unknown type"),
    (b'{"type": "sample", "kind": "imu", "t": 1, "fields": {}}', "no stream"),
    (b'{"type": "sample", "stream": "imu", "t": 1, "fields": {}}', "no kind"),
    (b'{"type": "sample", "stream": "x", "kind": "warp_drive", "t": 1, "fields": {}}',
     "unknown kind"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": "noon", "fields": {}}',
     "bad time"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": 3}', "no fields"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": 0.01, '
     b'"dtheta": [0, 0, 0]}}', "missing field"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": 0.01, '
     b'"dtheta": [0, 0], "dv": [0, 0, 0]}}', "wrong shape"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": 0.01, '
     b'"dtheta": [0, 0, "x"], "dv": [0, 0, 0]}}', "not a number"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": 0.01, '
     b'"dtheta": [0, 0, null], "dv": [0, 0, 0]}}', "not a number"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": -0.01, '
     b'"dtheta": [0, 0, 0], "dv": [0, 0, 0]}}', "not positive"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": 0.01, '
     b'"dtheta": [0, 0, 0], "dv": [0, 0, 0], "dtehta": [0, 0, 0]}}', "unknown field"),
    (b'{"type": "sample", "stream": "imu", "kind": "imu", "t": 1, "fields": {"dt": 0.01, '
     b'"dtheta": [0, 0, 1e999], "dv": [0, 0, 0]}}', "not finite"),
    (b'{"type": "sample", "stream": "r", "kind": "range", "t": 1, "fields": {"range": 5.0, '
     b'"transponder_id": 1.5}}', "not an integer"),
    (b'{"type": "sample", "stream": "g", "kind": "gnss_position", "t": 1, "fields": '
     b'{"p_ES_E": [1, 2, 3]}, "sigma": [1, -1, 1]}', "negative sigma"),
    (b'{"type": "sample", "stream": "g", "kind": "gnss_position", "t": 1, "fields": '
     b'{"p_ES_E": [1, 2, 3]}, "cov": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}', "cov not symmetric"),
    (b'{"type": "header", "protocol": "nmea", "version": 1, "streams": {}}', "bad header"),
    (b'{"type": "header", "protocol": "navlab-stream", "version": 2, "streams": {}}',
     "bad header"),
    (b'{"type": "header", "protocol": "navlab-stream", "version": 1, "streams": {"a": '
     b'{"kind": "imu", "R_BS": [[2, 0, 0], [0, 1, 0], [0, 0, 1]]}}}', "bad header"),
    (b"\xff\xfe\x00", "not UTF-8"),
]


def test_malformed_lines_are_counted_by_reason_and_never_stop_the_decoder():
    dec, enc = Decoder(), Encoder()
    good = enc.sample("imu", "imu", 0.01, {"dt": 0.01, "dtheta": [0.0, 0.0, 1e-4],
                                           "dv": [0.0, 0.0, -0.098]})
    for line, reason in BAD_LINES:
        assert dec.feed(line) is None, line
        assert dec.rejected[reason] >= 1, (line, dict(dec.rejected))
        assert isinstance(dec.feed(good), Sample)  # the next good line still decodes
    assert sum(dec.rejected.values()) == len(BAD_LINES)
    assert dec.accepted == len(BAD_LINES)
    ln, msg = dec.errors[-1]
    assert ln == 2 * len(BAD_LINES) - 1 and msg.startswith("not UTF-8")
    assert dec.feed(b"   \n") is None and sum(dec.rejected.values()) == len(BAD_LINES)


def test_header_describes_kind_and_mounting_and_a_kind_mismatch_is_rejected():
    R = zyx2R(0.1, -0.2, 0.3)
    s = Stream("dvl", "dvl_bottom_track", np.array([1.0]),
               {"v_ES_S": np.array([[1.0, 0.0, 0.1]])}, R_BS=R, p_BS_B=np.array([0.8, 0, 0.3]),
               params={"rate": 2.0, "note": "x", "arr": np.arange(3)})
    enc, dec = Encoder("me"), Decoder()
    h = dec.feed(enc.header([StreamInfo.from_stream(s)], {"gps_week": 2345}))
    assert isinstance(h, Header) and h.source == "me" and h.meta == {"gps_week": 2345}
    info = h.streams["dvl"]
    assert info.kind == "dvl_bottom_track" and np.array_equal(info.R_BS, R)
    assert np.array_equal(info.p_BS_B, [0.8, 0, 0.3])
    assert info.params == {"rate": 2.0, "note": "x", "arr": [0, 1, 2]}
    empty = info.empty_stream()
    assert empty.kind == "dvl_bottom_track" and len(empty.t) == 0
    assert np.array_equal(empty.R_BS, R)
    bad = enc.sample("dvl", "depth", 2.0, {"depth": 3.0})
    assert dec.feed(bad) is None and dec.rejected["kind mismatch"] == 1
    assert isinstance(dec.feed(enc.end()), End)


def test_seq_gaps_count_lost_and_reordered_messages():
    enc, dec = Encoder(), Decoder()
    lines = [enc.sample("d", "depth", float(k), {"depth": 1.0}) for k in range(10)]
    for k in (0, 1, 2, 5, 6, 4, 7, 9):  # 3, 8 lost; 4 late
        dec.feed(lines[k])
    assert dec.lost == 2 and dec.reordered == 1


# --------------------------------------------------------------------------- NMEA


def test_checksum_matches_published_sentences():
    # the classic NMEA 0183 examples (e.g. gpsd's "NMEA Revealed"), with their checksums
    for s in ("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47",
              "GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A",
              "GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48"):
        body, cs = s.split("*")
        assert checksum(body) == cs
        assert sentence(body) == f"${s}\r\n".encode()


def _solution(t, lat_deg, lon_deg, h, v, yaw_deg):
    return {"t": t, "lat": np.radians(lat_deg), "lon": np.radians(lon_deg), "height": h,
            "v_EB_N": np.array(v), "roll": 0.0, "pitch": 0.0, "yaw": np.radians(yaw_deg)}


def test_nmea_output_parses_with_pynmea2_and_round_trips_through_the_input():
    w = NmeaWriter("IN", leap_seconds=18)
    d = NmeaDecoder("ins", date=dt.date(2026, 12, 20))
    cases = [(1234.56 + 18, 59.123456789, 10.987654321, 123.456, [3.0, 4.0, 0.1], 359.9996),
             (86399.995 + 18, -33.999999999, -70.000000001, -12.3, [-1.0, 0.0, 0], 0.0),
             (43200.0 + 18, 0.5, 179.99999999, 0.0, [0.0, -2.0, 0.0], 180.0)]
    for t, lat, lon, h, v, yaw in cases:
        lines = w.lines(_solution(t, lat, lon, h, v, yaw))
        assert [ln[3:6] for ln in lines] == [b"GGA", b"HDT", b"VTG"]
        for ln in lines:
            assert len(ln) <= 82 + 2 and ln.startswith(b"$IN") and ln.endswith(b"\r\n")
            pynmea2.parse(ln.decode().strip(), check=True)
        gga = pynmea2.parse(lines[0].decode().strip())
        assert abs(gga.latitude - lat) < 1e-9 and abs(gga.longitude - lon) < 1e-9
        samples = [s for ln in lines for s in d.feed(ln)]
        pos, hdg, vtg = samples
        from navlab.nvector import n_E2lat_lon, p_EB_E2n_EB_E

        n, z = p_EB_E2n_EB_E(pos.values["p_ES_E"])
        la, lo = np.degrees(n_E2lat_lon(n))
        # 7 decimals of a minute: 1.7e-9 deg (0.2 mm); heights to the millimetre
        assert abs(la - lat) < 2e-9 and abs((lo - lon + 180) % 360 - 180) < 2e-9
        assert abs(-z - h) < 6e-4
        assert pos.t % 86400 == pytest.approx(t % 86400, abs=6e-3)  # centiseconds
        assert hdg.t == pos.t and abs((np.degrees(hdg.values["heading"]) - yaw + 180) % 360
                                      - 180) < 6e-4
        assert vtg.values["speed_over_ground"] == pytest.approx(np.hypot(v[0], v[1]),
                                                                abs=1e-3)
    assert not d.rejected


def test_streaming_nmea_gives_the_batch_importers_streams(tmp_path):
    w = NmeaWriter("GP", ("GGA", "HDT"), leap_seconds=18)
    lines = []
    for k in range(30):
        t = 86390.0 + k  # across midnight
        if k % 10 == 0:
            day = dt.date(2026, 12, 20) + dt.timedelta(days=int(t // 86400))
            hh = time.strftime("%H%M%S", time.gmtime(t % 86400))
            body = (f"GPRMC,{hh}.00,A,5907.4074,N,01059.2593,E,{k * 0.5:.1f},{k * 3.0:.1f},"
                    f"{day:%d%m%y},,")
            lines.append(sentence(body))
        gga, hdt = w.lines(_solution(t + 18, 59.1 + k * 1e-5, 10.9, 50.0 + k, [0, 0, 0],
                                     k * 11.0))
        gga = gga.replace(b",,,", b",9,0.8,")  # satellites and HDOP
        body = gga[1:gga.index(b"*")].decode()
        lines += [sentence(body), hdt]
    lines.insert(5, b"$GPGGA,garbage*00\r\n")
    lines.insert(9, sentence("GPGSV,3,1,11,03,03,111,00"))
    log = tmp_path / "log.nmea"
    log.write_bytes(b"".join(lines))
    batch = read_nmea(log, name="gnss").streams
    d = NmeaDecoder("gnss")
    got: dict[str, list[Sample]] = {}
    for ln in lines:
        for s in d.feed(ln):
            got.setdefault(s.stream, []).append(s)
    assert d.rejected == {"bad checksum": 1} and d.ignored == {"GSV": 1}
    for name in ("gnss", "gnss_rmc", "gnss_heading"):
        b, g = batch[name], got[name]
        assert np.array_equal(b.t, [s.t for s in g]), name
        for f, a in b.fields.items():
            assert np.array_equal(a, np.array([s.values[f] for s in g]), equal_nan=True), f
        if b.quality is not None:
            assert np.array_equal(b.quality, [s.values["quality"] for s in g])
    assert d.gps_week == batch["gnss"].params["gps_week"]


def test_nmea_input_rejects_bad_sentences_and_holds_until_dated():
    d = NmeaDecoder("g")
    gga = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
    assert d.feed(gga) == []  # no date yet: held
    old = sentence("GPRMC,123520,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W")
    assert d.feed(old) == [] and d.rejected["impossible value"] == 2  # 1994: leap unknown
    d = NmeaDecoder("g")
    assert d.feed(gga) == []
    assert d.feed(b"$GPHDT,95.0,T*00") == []  # bad checksum
    out = d.feed(sentence("GPRMC,123520,A,4807.038,N,01131.000,E,022.4,084.4,231226,003.1,W"))
    assert [s.stream for s in out] == ["g", "g_rmc"]
    assert out[1].t - out[0].t == 1.0
    assert d.feed(sentence("GPGGA,123521,4899.000,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,")
                  ) == []
    assert d.rejected["impossible value"] == 1 and d.rejected["bad checksum"] == 1
    assert d.feed(sentence("GPVTG,054.7,T,034.4,M,005.5,N,010.2,K"))[0].values[
        "speed_over_ground"] == pytest.approx(5.5 * 1852 / 3600)
    d2 = NmeaDecoder("h", date=dt.date(2026, 1, 1))
    assert d2.feed(sentence("HEHDT,95.0,T")) == [] and d2.rejected["untimed"] == 1


# --------------------------------------------------------------------------- specs


def test_specs_parse_and_bad_ones_name_the_spec():
    s = parse_spec("nmea+udp://:10110?name=gps&date=2026-12-20")
    assert (s.scheme, s.fmt, s.host, s.port, s.options["name"]) == ("udp", "nmea", "", 10110,
                                                                   "gps")
    assert parse_spec("tcp-listen://127.0.0.1:0").scheme == "tcp-listen"
    assert parse_spec("tcp://[::1]:5000").host == "::1"
    assert parse_spec("file:/tmp/x.nmea").fmt == "nmea"
    assert parse_spec("json+file:x.nmea").fmt == "json"
    assert parse_spec("-").scheme == "stdio"
    for bad, why in (("", "an empty source/sink spec"),
                     ("udp://host", "expected udp://HOST:PORT"),
                     ("udp://host:99999", "Port out of range"),
                     ("ftp://a:1", "unknown scheme 'ftp'"),
                     ("x.jsonl", "a file path is written file:PATH"),
                     ("file:", "file: needs a path"),
                     ("udp://h:1?x", "options after '\\?' are key=value"),
                     ("udp://h:1/path", "expected udp://HOST:PORT")):
        with pytest.raises(SpecError, match=why) as exc:
            parse_spec(bad)
        assert bad in str(exc.value)
    with pytest.raises(SpecError, match="nmea lines are not possible"):
        parse_spec("nmea+udp://:1", allowed=("json",))


# --------------------------------------------------------------------------- sockets


def _read_until(src, n, timeout=5.0):
    import selectors

    sel = selectors.DefaultSelector()
    src.register(sel)
    got, t_end = [], time.monotonic() + timeout
    while len(got) < n and time.monotonic() < t_end:
        for key, _ in sel.select(0.05):
            got += src.read(key)
    return got


def test_udp_source_and_sink_on_localhost():
    src = open_source("udp://127.0.0.1:0")
    sink = open_sink(f"udp://127.0.0.1:{src.address[1]}?max=100")
    lines = [f'{{"k": {k}}}\n'.encode() for k in range(50)]
    sink.write(lines)  # packed in datagrams of at most 100 bytes
    got = _read_until(src, 50)
    assert [g[1] + b"\n" for g in got] == lines
    assert all(g[0].startswith("127.0.0.1:") for g in got)
    sink.close()
    src.close()


@pytest.mark.parametrize("server", ["source", "sink"])
def test_tcp_both_ways_round_trip_and_end_on_close(server):
    lines = [f"line {k}\n".encode() * (1 + k % 3) for k in range(200)]
    if server == "source":
        src = open_source("tcp-listen://127.0.0.1:0")
        sink = open_sink(f"tcp://127.0.0.1:{src.address[1]}")
    else:
        sink = open_sink("tcp-listen://127.0.0.1:0")
        box = {}
        th = threading.Thread(target=lambda: box.setdefault(
            "src", open_source(f"tcp://127.0.0.1:{sink.address[1]}")))
        th.start()
        assert sink.wait_client(5.0)
        th.join()
        src = box["src"]
    sink.write(lines)
    sink.close()
    got = _read_until(src, sum(ln.count(b"\n") for ln in lines))
    assert b"".join(g[1] + b"\n" for g in got) == b"".join(lines)
    _read_until(src, 1, timeout=0.3)
    assert src.done
    src.close()


def test_files_and_pipes(tmp_path):
    p = tmp_path / "a.jsonl"
    sink = open_sink(f"file:{p}")
    sink.write([b"one\n", b"two\n"])
    sink.close()
    src = open_source(f"file:{p}")
    assert not src.live and [g[1] for g in src.read()] == [b"one", b"two"] and src.done
    r, w = os.pipe()
    os.write(w, b"x\ny")
    os.close(w)
    pipe = open_source(f"file:/dev/fd/{r}")
    assert pipe.live
    assert [g[1] for g in _read_until(pipe, 2)] == [b"x", b"y"] and pipe.done
    pipe.close()
    with pytest.raises(SpecError, match="cannot open"):
        open_source(f"file:{tmp_path / 'missing'}")


# --------------------------------------------------------------------------- replay


def _recording(tmp_path, T=4.0, rate=100.0):
    """A small dataset written by hand: IMU, GNSS (cov, quality, a NaN fix), USBL, range."""
    rng = np.random.default_rng(5)
    n = int(T * rate)
    t = np.arange(1, n + 1) / rate
    imu = Stream("imu", "imu", t, {"dt": np.full(n, 1 / rate), "dtheta": rng.normal(size=(n, 3))
                                   * 1e-4, "dv": rng.normal(size=(n, 3)) * 1e-2},
                 params={"rate": rate})
    tg = np.arange(0.5, T, 0.5)
    p = np.array([3.1e6, 5.9e5, 5.49e6]) + rng.normal(size=(tg.size, 3))
    p[2] = np.nan
    cov = np.broadcast_to(np.diag([1.0, 2.0, 3.0]), (tg.size, 3, 3)).copy()
    cov[2] = np.nan
    gnss = Stream("gnss", "gnss_position", tg, {"p_ES_E": p}, cov=cov,
                  quality=np.where(np.isnan(p[:, 0]), 0, 4), p_BS_B=np.array([0, 0, -1.0]))
    tu = np.arange(1.0, T, 1.0)
    usbl = Stream("usbl", "usbl", tu, {"p_ES_E": p[: tu.size] + 1.0},
                  sigma=np.ones((tu.size, 3)))
    rg = Stream("rng", "range", tu, {"range": np.full(tu.size, 100.0),
                                     "transponder_id": np.arange(tu.size)})
    ds = Dataset({"imu": imu, "gnss": gnss, "usbl": usbl, "rng": rg}, meta={"gps_week": 2345})
    path = tmp_path / "rec.h5"
    write_dataset(path, ds)
    return ds, path


def _decode(path):
    dec = Decoder()
    msgs = [dec.feed(ln) for ln in path.read_bytes().splitlines()]
    assert not dec.rejected and dec.lost == 0
    return [m for m in msgs if m is not None]


def test_replay_sends_every_sample_bit_for_bit_in_time_order(tmp_path):
    ds, path = _recording(tmp_path)
    out = tmp_path / "out.jsonl"
    sink = open_sink(f"file:{out}")
    with open_recording(path) as rec:
        stats = replay(rec, [sink], speed=None, chunk=0.7)  # windows cut through the data
    sink.close()
    msgs = _decode(out)
    assert isinstance(msgs[0], Header) and isinstance(msgs[-1], End)
    assert msgs[0].meta["gps_week"] == 2345
    assert np.array_equal(msgs[0].streams["gnss"].p_BS_B, [0, 0, -1])
    # the header says which streams carry their own σ/covariance (a model needs to know)
    h = msgs[0].streams
    assert (h["gnss"].uncertainty, h["usbl"].uncertainty, h["imu"].uncertainty) == \
        ("cov", "sigma", None)
    assert h["gnss"].empty_stream().cov.shape == (0, 3, 3)
    assert h["usbl"].empty_stream().sigma.shape == (0, 3)
    assert h["imu"].empty_stream().sigma is None
    samples = [m for m in msgs if isinstance(m, Sample)]
    t = [s.t for s in samples]
    assert t == sorted(t)
    # equal times: the aiding samples first, then the IMU (as the batch filter sees them)
    at1 = [s.stream for s in samples if s.t == 1.0]
    assert at1 == ["gnss", "usbl", "rng", "imu"]
    assert stats.samples == {n: len(s.t) for n, s in ds.streams.items()}
    for name, s in ds.streams.items():
        got = [x for x in samples if x.stream == name]
        assert np.array_equal(s.t, [x.t for x in got])
        for f, a in s.fields.items():
            assert np.array_equal(a, np.array([x.values[f] for x in got]), equal_nan=True)
        for k in ("sigma", "cov", "quality"):
            if getattr(s, k) is not None:
                assert np.array_equal(getattr(s, k), np.array([x.values[k] for x in got]),
                                      equal_nan=True)


def test_replay_delays_are_seeded_and_late_samples_keep_their_stamp(tmp_path):
    ds, path = _recording(tmp_path, T=30.0, rate=20.0)

    def run(seed):
        out = tmp_path / f"d{seed}.jsonl"
        sink = open_sink(f"file:{out}")
        with open_recording(path) as rec:
            replay(rec, [sink], speed=None, delays={"usbl": parse_delay("usbl=2..5s")},
                   seed=seed, chunk=3.0)
        sink.close()
        return [m for m in _decode(out) if isinstance(m, Sample)]

    a, b, c = run(1), run(1), run(2)
    assert [(s.stream, s.t) for s in a] == [(s.stream, s.t) for s in b]
    assert [(s.stream, s.t) for s in a] != [(s.stream, s.t) for s in c]
    imu_t = -np.inf
    delays = []
    for s in a:
        if s.stream == "imu":
            imu_t = s.t
        elif s.stream == "usbl":
            delays.append(imu_t - s.t)  # IMU time already sent when the fix arrives
        else:
            assert s.t <= imu_t + 0.05 + 1e-9  # on time
    delays = np.array(delays)
    assert np.array_equal(sorted(s.t for s in a if s.stream == "usbl"), ds.streams["usbl"].t)
    assert delays.size == 29 and (delays[:-1] > 2.0 - 0.05).all() and (delays <= 5.0).all()
    assert delays[:-1].std() > 0.5  # random, not constant


def test_replay_paces_at_n_times_real_time(tmp_path):
    _, path = _recording(tmp_path, T=2.0, rate=10.0)
    now = [0.0]
    sent = []

    class Clock:  # no wall clock in the test: an injected one
        def __call__(self):
            return now[0]

    class Rec:
        spec = parse_spec("-")

        def write(self, lines):
            sent.append((now[0], len(lines)))

    def sleep(s):
        now[0] += s

    with open_recording(path) as rec:
        replay(rec, [Rec()], speed=4.0, clock=Clock(), sleep=sleep, header_every=1e9)
    # first sample at t = 0.1 s leaves at wall 0; the one at t = 2.0 s at (2.0 - 0.1) / 4
    assert sent[0] == (0.0, 1)  # header
    assert sent[-2][0] == pytest.approx(1.9 / 4)
    assert sent[1][0] == 0.0


def test_inputs_merge_files_exactly_by_time(tmp_path):
    enc = Encoder()
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    a.write_bytes(b"".join([enc.header([StreamInfo("d1", "depth")])] +
                           [enc.sample("d1", "depth", t, {"depth": t}) for t in (1, 3, 5, 7)]))
    enc = Encoder()
    b.write_bytes(b"".join([enc.header([StreamInfo("d2", "depth")])] +
                           [enc.sample("d2", "depth", t, {"depth": t}) for t in (2, 3.5, 4, 9)]
                           + [b"garbage\n", enc.end()]))
    ins = Inputs([f"file:{a}", f"file:{b}"])
    assert ins.wait_streams(["d1", "d2"], 1.0) == []
    got = []
    while not ins.done:
        ins.poll(0.0)
        got += ins.ready(limit=2)
    assert [r.sample.t for r in got] == [1, 2, 3, 3.5, 4, 5, 7, 9]
    assert ins.inputs[1].rejected() == {"not JSON": 1}
    ins.close()


def test_udp_inputs_end_when_every_sender_has_sent_end():
    ins = Inputs(["udp://127.0.0.1:0"])
    port = ins.inputs[0].source.address[1]
    sink = open_sink(f"udp://127.0.0.1:{port}")
    enc = Encoder()
    sink.write([enc.header([StreamInfo("d", "depth")])])
    sink.write([enc.sample("d", "depth", float(k), {"depth": 1.0}) for k in range(5)])
    assert ins.wait_streams(["d"], 5.0) == []
    got = []
    t_end = time.monotonic() + 5
    while len(got) < 5 and time.monotonic() < t_end:
        ins.poll(0.05)
        got += ins.ready()
    assert not ins.done
    sink.write([enc.end()])
    while not ins.done and time.monotonic() < t_end:
        ins.poll(0.05)
    assert ins.done and [r.sample.t for r in got] == [0, 1, 2, 3, 4]
    sink.close()
    ins.close()


def test_a_port_in_use_is_a_clear_error():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    try:
        with pytest.raises(SpecError, match="cannot bind"):
            open_source(f"udp://127.0.0.1:{s.getsockname()[1]}")
    finally:
        s.close()


def test_solution_lines_are_json_of_the_row():
    """``Encoder.solution`` writes the text itself (once per IMU sample): parsed back it is
    the row — floats bit for bit (the shortest round-trip repr), NaN and ±inf as null, numpy
    vectors and scalars, ints, bools, strings, nested arrays — and its bytes are those of
    ``json.dumps`` of the row made JSON (``seq`` last)."""
    import math

    from navlab.realtime.protocol import jsonable

    rng = np.random.default_rng(2)
    enc = Encoder()
    for k in range(200):
        v = rng.normal(size=3) * 10.0 ** rng.integers(-300, 300, 3)
        row = {"t": float(k) * 0.005, "lat": float(rng.normal()), "lon": -0.0,
               "height": float(rng.normal()) * 1e300, "v_EB_N": v,
               "sigma_p_EB_N": np.array([np.nan, np.inf, 1e-320]), "roll": math.nan,
               "pitch": -math.inf, "revision": k % 2, "part": "nav\"é", "flag": k % 3 == 0,
               "none": None, "x": np.float64(2.5), "i": np.int64(-7), "m": np.eye(2)}
        line = enc.solution(row)
        obj = json.loads(line)
        assert list(obj) == ["type", *row, "seq"] and obj["seq"] == k
        assert obj["v_EB_N"] == v.tolist() and obj["sigma_p_EB_N"] == [None, None, 1e-320]
        assert obj["roll"] is None and obj["pitch"] is None and obj["part"] == "nav\"é"
        ref = {"type": "solution", **jsonable(row), "seq": k}
        assert line == json.dumps(ref, allow_nan=False, separators=(",", ":")).encode() + b"\n"


def test_latency_histogram_quantiles_within_a_bin():
    """The bounded latency histogram (``navlab.realtime.live.Latency``, 50 bins a decade)
    gives numpy's p50/p99 of the same samples to a bin's width (±2.3 %), the exact max."""
    from navlab.realtime.live import Latency

    x = np.random.default_rng(4).lognormal(-7.0, 1.0, 20_000)
    lat = Latency()
    for v in x.tolist():
        lat.add(v)
    s = lat.summary()
    assert s["n"] == x.size and s["max"] == x.max()
    for q, key in ((50, "p50"), (99, "p99")):
        assert abs(s[key] / np.percentile(x, q) - 1.0) < 0.024, (key, s[key])


def test_spin_with_priority_is_refused_before_anything_starts():
    """``--spin --priority``: a real-time thread that never sleeps would hold its core — a
    clear InputError naming both, before the kernels load or an input opens."""
    from navlab.errors import InputError
    from navlab.realtime.live import run_realtime

    with pytest.raises(InputError, match="--spin with --priority"):
        run_realtime(None, ["udp://127.0.0.1:0"], [], spin=True, priority=10)


def test_the_idle_collector_leaves_a_callers_frozen_objects_frozen():
    """The realtime loop's garbage-collector handling restores the collector and leaves
    objects the caller froze before it frozen; with nothing frozen before it unfreezes."""
    import gc

    from navlab.realtime.live import _IdleGC

    enabled = gc.isenabled()
    try:
        gc.freeze()
        before = gc.get_freeze_count()
        c = _IdleGC()
        c.start()
        c.restore()
        assert gc.get_freeze_count() >= before > 0 and gc.isenabled() == enabled
        gc.unfreeze()
        c = _IdleGC()
        c.start()
        assert gc.get_freeze_count() > 0 and not gc.isenabled()
        c.restore()
        assert gc.get_freeze_count() == 0 and gc.isenabled() == enabled
    finally:
        gc.unfreeze()
        if enabled:
            gc.enable()
