"""Print the figures of docs/interaction.md, from the set-ups of fpr_sim/test/test_contact.py (which checks them).

    source scripts/env.sh && python scripts/contact_figures.py
"""
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fpr_sim" / "test"))
import test_contact as setups  # noqa: E402


def main() -> None:
    _, depth, force, left_over = setups.held_on_floor()
    print(f"static push: d = {depth * 1e3:.4f} mm, F_z = {force[2]:.5f} N, "
          f"k d^1.5 = {setups.STIFFNESS * depth ** 1.5:.5f} N, weight less thrusts (z) = {left_over[2]:.5f} N")
    grip = setups.FRICTION * 9.81
    velocity, force = setups.slide(0.5 * grip)
    creep = setups.EPS * 0.5 / math.sqrt(0.75)
    print(f"stick: v = {velocity[0] * 1e3:.4f} mm/s (closed form {creep * 1e3:.4f}), F_t = {force[0]:.5f} N")
    velocity, force = setups.slide(2.0 * grip)
    print(f"slip: v after 3 s = {velocity[0]:.5f} m/s (closed form {3.0 * grip:.5f}), F_t = {force[0]:.5f} N "
          f"(mu N = {grip:.5f})")
    totals, touching, start = setups.bounce()
    energies = [round(float(flight[0] - start), 4) for flight in setups.flights(totals, touching)]
    print(f"bounce: each flight's energy less the start's {energies} J; largest rise over a step "
          f"{(totals[1:] - totals[:-1]).max():.2e} J")
    for case in setups.PEG_CASES:
        into_wall, into_bottom, _ = setups.peg_depths(*case)
        print(f"peg (face above the entry, sideways speed, pitch) = {case}: {into_wall * 1e3:.2f} mm into the wall, "
              f"{into_bottom * 1e3:.2f} mm into the bottom")


if __name__ == "__main__":
    main()
