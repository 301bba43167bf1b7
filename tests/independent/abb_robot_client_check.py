"""Checks the simulated controller with abb_robot_client (a widely used PC-side EGM/RWS client
library, independent of this project), and the project's EGM receiver with a robot-side
sender built on that library's protobuf messages.

Usage:
  abb_robot_client_check.py client EGM_PORT RWS_URL   read joints over EGM and RWS 1.0
  abb_robot_client_check.py robot TARGET_PORT COUNT   send COUNT EgmRobot datagrams
"""
import socket
import sys
import time

from abb_robot_client.egm import EGM
from abb_robot_client.rws import RWS
from abb_robot_client._egm_protobuf import egm_pb2


def client(egm_port: int, rws_url: str) -> None:
    egm = EGM(port=egm_port)
    n = 0
    deadline = time.time() + 10
    while n < 50 and time.time() < deadline:
        ok, state = egm.receive_from_robot(timeout=1.0)
        if ok:
            assert len(state.joint_angles) == 6, state.joint_angles
            assert state.motors_on and state.rapid_running
            n += 1
    assert n == 50, f"only {n} EGM messages"
    rws = RWS(rws_url, "Default User", "robotics")
    jt = rws.get_jointtarget()
    assert len(jt.robax) == 6
    assert rws.get_execution_state().ctrlexecstate == "running"
    print(f"ok egm {n} rws {[round(float(v), 4) for v in jt.robax]}")


def robot(port: int, count: int) -> None:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for k in range(1, count + 1):
        msg = egm_pb2.EgmRobot()
        msg.header.seqno = k
        msg.header.tm = 4 * k
        msg.header.mtype = egm_pb2.EgmHeader.MSGTYPE_DATA
        msg.feedBack.joints.joints.extend([0.5 * k, -1.0, 2.0, -3.0, 4.5, 90.0])
        msg.feedBack.time.sec = 1_700_000_000 + k
        msg.feedBack.time.usec = 250_000
        msg.motorState.state = egm_pb2.EgmMotorState.MOTORS_ON
        msg.rapidExecState.state = egm_pb2.EgmRapidCtrlExecState.RAPID_RUNNING
        s.sendto(msg.SerializeToString(), ("127.0.0.1", port))
        time.sleep(0.004)
    print(f"sent {count}")


if __name__ == "__main__":
    if sys.argv[1] == "client":
        client(int(sys.argv[2]), sys.argv[3])
    else:
        robot(int(sys.argv[2]), int(sys.argv[3]))
