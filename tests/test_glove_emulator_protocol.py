"""Byte-level protocol of the emulated CDF board over a real pseudo-terminal."""

from __future__ import annotations

import signal
import struct

import pytest
from pymodbus.client import ModbusSerialClient
from pymodbus.exceptions import ModbusException

from glove_bridge import rtu
from glove_bridge.emulator.firmware import BoardFirmware
from glove_bridge.emulator.operator_hand import OperatorHand, OperatorHandConfig
from glove_bridge.registers import Reg, signed_offset_word

from .conftest import wait_for_line
from .helpers.glove import RawClient, start_glove_emulator


@pytest.mark.parametrize("address, words", [(0x0001, 21), (0x0003, 5), (0x0005, 5), (0x0006, 5), (0x0080, 11)])
@pytest.mark.parametrize("count", [1, 21, 125])
def test_reads_have_fixed_length_whatever_the_count(flat_board, address, words, count):
    _, _, client = flat_board
    reply = client.ask(rtu.read_request(address, count), expect=5 + 2 * words)
    assert len(reply) == 5 + 2 * words
    assert reply[:3] == bytes([1, 3, 2 * words])
    assert rtu.crc16(reply[:-2]) == reply[-2:]
    assert client.ask(b"", wait_s=0.02) == b"", "nothing must follow the fixed-length reply"


def test_flat_pose_reads_about_500_and_speed_words_zero(flat_board):
    _, _, client = flat_board
    words = rtu.parse_read_reply(client.ask(rtu.read_request(1, 21), expect=47), 21)
    pots = [w for i, w in enumerate(words) if i not in (0, 5, 9, 13, 17)]
    assert all(abs(w - 500) <= 4 for w in pots), words
    assert rtu.parse_read_reply(client.ask(rtu.read_request(3, 5), expect=15), 5) == [0] * 5


def good_read() -> bytes:
    return rtu.read_request(1, 21)


SILENT_CASES = {
    "short frame": good_read()[:5],
    "bad crc": good_read()[:-1] + bytes([good_read()[-1] ^ 0x01]),
    "wrong slave": rtu.read_request(1, 21, slave=2),
    "unknown function": rtu.with_crc(bytes([1, 0x04, 0, 1, 0, 21])),
    "exception-prone function 0x2B": rtu.with_crc(bytes([1, 0x2B, 0x0E, 1, 0])),
    "unhandled read 0x00C0": rtu.read_request(Reg.CALIB_STATUS, 1),
    "unhandled read 0x00C1": rtu.read_request(Reg.CALIB_VALUES, 4),
    "unhandled read 0x0002": rtu.read_request(Reg.SERVO_TARGETS, 5),
    "byte count != 2 x count": rtu.with_crc(struct.pack(">BBHHB", 1, 0x10, 2, 5, 9) + bytes(9)),
    "servo targets with 4 words": rtu.write_multiple_request(Reg.SERVO_TARGETS, [1, 2, 3, 4]),
    "torque with 5 registers": rtu.write_multiple_request(Reg.TORQUE, [1, 2, 3, 4, 5]),
    "lra with 5 registers": rtu.write_multiple_request(Reg.LRA, [0xFFFF] * 5),
}


@pytest.mark.parametrize("case", list(SILENT_CASES))
def test_firmware_is_silent_on_every_error(flat_board, case):
    _, _, client = flat_board
    assert client.ask(SILENT_CASES[case], wait_s=0.06) == b""
    # and the board still answers the next good request
    assert len(client.ask(good_read(), expect=47)) == 47


def test_writes_echo_and_act(flat_board):
    _, _, client = flat_board
    for address, values in ((Reg.SERVO_TARGETS, [2048] * 5), (Reg.TORQUE, [0] * 10), (Reg.LRA, [0x0136] * 6),
                            (0x0123, [7, 8])):
        reply = client.ask(rtu.write_multiple_request(address, values), expect=8)
        assert reply == rtu.write_multiple_reply(address, len(values))
    for address in (Reg.BEEP, Reg.ZERO_CALIBRATION):
        frame = rtu.write_single_request(address, 1)
        assert client.ask(frame, expect=8) == frame


def test_zero_calibration_captures_current_pose(procs, tmp_path):
    _, link = start_glove_emulator(procs, tmp_path, "--pose", "grasp", "--noise", "0", "--drift", "0",
                                   "--zero-error", "0")
    client = RawClient(link)
    try:
        before = rtu.parse_read_reply(client.ask(rtu.read_request(1, 21), expect=47), 21)
        assert max(abs(w - 500) for w in before) > 300    # grasp is far from the flat zero
        assert len(client.ask(rtu.write_single_request(Reg.ZERO_CALIBRATION, 1), expect=8)) == 8
        after = rtu.parse_read_reply(client.ask(rtu.read_request(1, 21), expect=47), 21)
        assert all(abs(w - 500) <= 2 for w in after), after
    finally:
        client.close()


def test_inverted_channel_and_wrap(procs, tmp_path):
    """Channel B is inverted on the board, so flexion raises every word; spread drives splits below zero (wrap)."""
    _, link = start_glove_emulator(procs, tmp_path, "--pose", "spread", "--noise", "0", "--drift", "0")
    client = RawClient(link)
    try:
        words = rtu.parse_read_reply(client.ask(rtu.read_request(1, 21), expect=47), 21)
        # pinky split (word 20) is -18 deg = -205 counts: 500 - 205 = 295 (no wrap yet)
        assert words[20] == pytest.approx(295, abs=2)
    finally:
        client.close()
    proc, link = start_glove_emulator(procs, tmp_path, "--pose-sequence", "fist,flat", "--noise", "0",
                                      "--drift", "0", name="g2")
    client = RawClient(link)
    try:
        fist = rtu.parse_read_reply(client.ask(rtu.read_request(1, 21), expect=47), 21)
        assert fist[7] > 2500, "inverted DIP channel must still read upward on flexion"
        client.ask(rtu.write_single_request(Reg.ZERO_CALIBRATION, 1), expect=8)   # zero = the fist
        proc.send_signal(signal.SIGUSR1)                                            # operator opens the hand
        wait_for_line(proc, "pose flat")
        flat = rtu.parse_read_reply(client.ask(rtu.read_request(1, 21), expect=47), 21)
        # flat is ~2900 counts below the fist zero: 500 - 2900 wraps modulo 65536
        assert flat[7] > 60000
        assert signed_offset_word(flat[7]) == pytest.approx(-(fist[7] - 500), abs=3)
    finally:
        client.close()


def test_servo_words_refresh_at_50hz():
    """Emulator time, not wall time: the servo word changes only at the board's 20 ms servo polls."""
    board = BoardFirmware(OperatorHand(OperatorHandConfig(static_pose="flat", noise_counts=0.0,
                                                          drift_counts_per_min=0.0)))
    assert board.handle(rtu.write_multiple_request(Reg.SERVO_TARGETS, [4000] * 5), 0.0) is not None  # slew up
    samples = []
    for ms in range(1, 300):
        reply = board.handle(rtu.read_request(1, 21), ms / 1000.0)
        samples.append((ms, rtu.parse_read_reply(reply, 21)[0]))
    changes = [t for (t, w), (_, w0) in zip(samples[1:], samples, strict=False) if w != w0]
    assert len(changes) >= 10, "the servo must be seen moving"
    gaps = [b - a for a, b in zip(changes, changes[1:], strict=False)]
    assert min(gaps) >= 20, gaps


def test_pymodbus_stock_client_and_raw_client_agree(flat_board):
    _, link, raw = flat_board
    raw_words = rtu.parse_read_reply(raw.ask(rtu.read_request(0x0080, 11), expect=27), 11)
    raw.close()
    client = ModbusSerialClient(port=link, baudrate=500000, timeout=0.2, retries=0)
    assert client.connect()
    try:
        rr = client.read_holding_registers(0x0080, count=11, device_id=1)
        assert not rr.isError() and rr.registers[:10:2] == raw_words[:10:2]
        rr = client.read_holding_registers(0x0001, count=21, device_id=1)
        assert len(rr.registers) == 21
        wr = client.write_registers(Reg.LRA, [0x0136] * 6, device_id=1)
        assert not wr.isError() and wr.address == Reg.LRA and wr.count == 6
        ws = client.write_register(Reg.BEEP, 1, device_id=1)
        assert not ws.isError()
        with pytest.raises(ModbusException, match="No response"):  # silent firmware: pymodbus times out
            client.read_holding_registers(Reg.CALIB_STATUS, count=1, device_id=1)
    finally:
        client.close()
    raw.port.open()
