"""A Simulation behind an in-memory board link, and the autopilot's end of it."""

from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, motor_command
from sitl.sim import SimConfig, Simulation


class Harness:
    """A Simulation and the autopilot's end of its board link."""

    def __init__(self, **config):
        a, b = MemoryTransport.pair("board")
        self.sim = Simulation(Endpoint(a, 1, COMP_BOARD), SimConfig(**config))
        self.pilot = Endpoint(b, 1, COMP_AUTOPILOT)
        self.seq = 0
        self.frames: list = []

    def command(self, codes=(127,) * 5, relays=0b111, lamps=0):
        self.seq = (self.seq + 1) & 0xFFFF
        self.pilot.send(motor_command(self.pilot.mav, self.seq, codes, relays, lamps))

    def run(self, seconds: float, codes=(127,) * 5, relays=0b111, lamps=0, command=True):
        """Step the board for ``seconds`` of sim time, answering every frame (or not)."""
        out = []
        for _ in range(round(seconds * self.sim.config.loop_hz)):
            if command:
                self.command(codes, relays, lamps)
            self.sim.step()
            out += self.pilot.recv()
        self.frames = out
        return out

    def of_type(self, kind: str) -> list:
        return [m for m in self.frames if m.get_type() == kind]
