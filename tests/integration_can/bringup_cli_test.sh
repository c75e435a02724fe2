#!/bin/bash
# Bring-up CLIs against the simulators: usage errors exit 2 with a message, and the happy paths of
# ioct-sdo, ioct-jog (with the dead-man pedal on ioct-modbus-sim), ioct-can-monitor and ioct-modbus-probe.
# Usage: bringup_cli_test.sh BIN_DIR
set -u
BIN=$1
PORT=$((30000 + RANDOM % 20000))
MODBUS_PORT=$((30000 + RANDOM % 20000))
EP=udp_multicast:239.74.163.2:$PORT
FAILURES=0
fail() { echo "FAILED: $*"; FAILURES=$((FAILURES + 1)); }
expect_rc() {  # expect_rc RC DESCRIPTION COMMAND...
  local want=$1 what=$2; shift 2
  local out rc
  out=$("$@" 2>&1); rc=$?
  if [ "$rc" != "$want" ]; then fail "$what: exit $rc, expected $want: $out"; fi
  LAST_OUTPUT=$out
}
CONTROL_PORT=$((30000 + RANDOM % 20000))
"$BIN/ioct-drive-sim" --can "$EP" --nodes 1 --no-stdin --control-port $CONTROL_PORT > /dev/null &
SIM=$!
"$BIN/ioct-modbus-sim" --endpoint tcp:127.0.0.1:$MODBUS_PORT --deadman 1 --no-stdin > /dev/null &
MODBUS=$!
trap 'kill $SIM $MODBUS 2>/dev/null; wait 2>/dev/null' EXIT
sleep 0.5

STATUS=$(/usr/bin/python3 -c "
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(2)
s.sendto(b'status', ('127.0.0.1', $CONTROL_PORT)); print(s.recv(65536).decode())")
echo "$STATUS" | grep -q '"node_id":1' || fail "control port status: $STATUS"
expect_rc 2 "drive-sim without --nodes" "$BIN/ioct-drive-sim" --can "$EP"
expect_rc 2 "drive-sim with a bad fault code" "$BIN/ioct-drive-sim" --can "$EP" --nodes 1 --fault-at 1:2:zz
expect_rc 2 "sdo without --can" "$BIN/ioct-sdo" --node 1 read 0x1000:0
expect_rc 2 "sdo with a bad endpoint" "$BIN/ioct-sdo" --can udp_multicast:10.0.0.1:5 --node 1 read 0x1000:0
echo "$LAST_OUTPUT" | grep -q "not a multicast group" || fail "bad endpoint message: $LAST_OUTPUT"
expect_rc 2 "jog without limits" "$BIN/ioct-jog" --can "$EP" --node 1 --by-um 5 --no-deadman
expect_rc 2 "jog --no-deadman on socketcan" "$BIN/ioct-jog" --can socketcan:can0 --node 1 --min-um 0 --max-um 1 --by-um 1 --no-deadman
expect_rc 0 "sdo read device type" "$BIN/ioct-sdo" --can "$EP" --node 1 read 0x1000:0
echo "$LAST_OUTPUT" | grep -q "0x00020192" || fail "device type output: $LAST_OUTPUT"
expect_rc 1 "sdo read of a missing object" "$BIN/ioct-sdo" --can "$EP" --node 1 read 0x2000:0
echo "$LAST_OUTPUT" | grep -q "0x06020000 object does not exist" || fail "abort text: $LAST_OUTPUT"
expect_rc 1 "sdo to a node nobody serves" "$BIN/ioct-sdo" --can "$EP" --node 9 --timeout-ms 100 read 0x1000:0
echo "$LAST_OUTPUT" | grep -q "timeout" || fail "timeout message: $LAST_OUTPUT"
expect_rc 0 "nmt start" "$BIN/ioct-sdo" --can "$EP" --node 1 nmt start
"$BIN/ioct-can-monitor" --can "$EP" --duration-s 2 > monitor.log 2>&1 &
MONITOR=$!
sleep 0.2
expect_rc 0 "jog 100 um with the dead-man held" "$BIN/ioct-jog" --can "$EP" --node 1 --min-um -500 --max-um 500 --by-um 100 --io tcp:127.0.0.1:$MODBUS_PORT
echo "$LAST_OUTPUT" | grep -Eq "reached (9[89]|10[01])\.[0-9] um" || fail "jog output (within the 2 um position window): $LAST_OUTPUT"
expect_rc 1 "jog beyond the limit" "$BIN/ioct-jog" --can "$EP" --node 1 --min-um -500 --max-um 500 --by-um 450 --io tcp:127.0.0.1:$MODBUS_PORT
echo "$LAST_OUTPUT" | grep -q "outside the limits" || fail "limit message: $LAST_OUTPUT"
wait $MONITOR
grep -q "SDO-request node 1: write 0x6040:00" monitor.log || fail "monitor did not decode the jog's controlword writes"
grep -q "heartbeat node 1: operational" monitor.log || fail "monitor did not decode heartbeats"
grep -q "summary:" monitor.log || fail "monitor summary missing"
expect_rc 0 "modbus probe" "$BIN/ioct-modbus-probe" --endpoint tcp:127.0.0.1:$MODBUS_PORT
echo "$LAST_OUTPUT" | grep -q "dead-man 1" || fail "probe output: $LAST_OUTPUT"
expect_rc 1 "modbus probe of nothing" "$BIN/ioct-modbus-probe" --endpoint tcp:127.0.0.1:1 --timeout-ms 50
if [ $FAILURES -ne 0 ]; then echo "$FAILURES failure(s)"; exit 1; fi
echo "bring-up CLIs: all checks passed"
