"""The lockstep bookkeeping (fpr_control.interface.lockstep) against honest, restarted, reset and lying peers."""
import pytest

from fpr_control.interface.lockstep import (
    MAX_STEP_JUMP,
    RESET_STEP_GAP,
    HeldCommands,
    StepAnswers,
    StepSequence,
    Verdict,
)


def run(sequence: StepSequence, steps) -> list[Verdict]:
    return [sequence.classify(step) for step in steps]


def test_an_honest_source_is_followed_step_by_step_and_a_resend_is_a_repeat():
    assert run(StepSequence(), [0, 1, 1, 2, 3]) == [Verdict.NEW, Verdict.NEW, Verdict.REPEAT, Verdict.NEW, Verdict.NEW]


@pytest.mark.parametrize("forged", [10**9, 2**63, 5 + MAX_STEP_JUMP + 1, 0, 2])
def test_one_forged_step_is_dropped_and_the_real_sequence_goes_on(forged):
    sequence = StepSequence()
    run(sequence, range(0, 6))
    verdict = sequence.classify(forged)
    assert verdict is (Verdict.JUMP if forged > 5 else Verdict.OLD)
    assert run(sequence, [6, 7]) == [Verdict.NEW, Verdict.NEW] and sequence.last == 7
    assert sequence.dropped == 1 and sequence.resyncs == 0


def test_forged_steps_interleaved_with_the_real_ones_never_move_the_reader():
    sequence = StepSequence()
    for step in range(100):
        assert sequence.classify(step) in (Verdict.NEW,)
        assert sequence.classify(10**9 + step) is Verdict.JUMP
    assert sequence.last == 99 and sequence.resyncs == 0


@pytest.mark.parametrize("first_of_new_run", [0, 3])
def test_a_restarted_source_announcing_its_first_state_twice_is_followed_at_once(first_of_new_run):
    sequence = StepSequence()
    run(sequence, range(500, 510))
    assert run(sequence, [first_of_new_run, first_of_new_run]) == [Verdict.OLD, Verdict.RESYNC]
    assert run(sequence, [first_of_new_run + 1]) == [Verdict.NEW] and sequence.resyncs == 1


def test_a_restarted_source_that_does_not_announce_is_followed_on_its_second_state():
    sequence = StepSequence()
    run(sequence, range(500, 510))
    assert run(sequence, [0, 1, 2]) == [Verdict.OLD, Verdict.RESYNC, Verdict.NEW]


def test_a_reset_gap_and_a_long_free_running_gap_are_followed_after_two_states():
    sequence = StepSequence()
    run(sequence, range(0, 10))
    assert run(sequence, [9 + RESET_STEP_GAP, 9 + RESET_STEP_GAP]) == [Verdict.JUMP, Verdict.RESYNC]
    sequence = StepSequence()
    run(sequence, range(0, 10))
    assert run(sequence, [5000, 5001, 5002]) == [Verdict.JUMP, Verdict.RESYNC, Verdict.NEW]


def test_two_forged_steps_that_do_not_continue_each_other_do_not_resync():
    sequence = StepSequence()
    run(sequence, range(0, 10))
    assert run(sequence, [10**9, 3 * 10**9, 0]) == [Verdict.JUMP, Verdict.JUMP, Verdict.OLD]
    assert sequence.last == 9


def test_forget_starts_a_new_sequence():
    sequence = StepSequence()
    run(sequence, range(0, 10))
    sequence.forget()
    assert sequence.classify(3) is Verdict.NEW


def test_a_new_sequence_announced_twice_is_followed_at_once_and_one_lie_moves_nothing():
    """What an attitude controller sees: setpoints 700.., a restarted simulator's step 0 sent twice, one forged step."""
    sequence = StepSequence()
    run(sequence, range(700, 710))
    assert sequence.classify(0) is Verdict.OLD          # the first of the announcement: a candidate only
    assert sequence.classify(0) is Verdict.RESYNC       # the second: followed
    assert sequence.classify(1) is Verdict.NEW
    assert sequence.classify(10**12) is Verdict.JUMP    # a lie
    assert sequence.classify(2) is Verdict.NEW and sequence.resyncs == 1


def test_answers_count_only_the_current_step():
    answers = StepAnswers(3)
    answers.begin(4)
    assert not answers.offer(0, 3) and not answers.offer(1, 10**9)
    assert answers.ahead == 1 and answers.missing == [1, 2, 3]
    assert answers.offer(0, 4) and answers.offer(2, 4) and answers.missing == [2] and not answers.complete
    assert answers.offer(1, 4) and answers.complete
    answers.begin(5)
    assert answers.missing == [1, 2, 3]


def test_a_free_running_plant_holds_each_drones_newest_command_and_never_applies_an_older_one_again():
    """Late commands are applied late, never twice: a re-sent or reordered command answering an older state than
    the one in force is refused; the steps integrated on a held command and the command's age are counted."""
    held = HeldCommands(3)
    assert held.offer(0, 10) and held.offer(1, 10) and held.offer(2, 9)
    held.step_integrated(10)
    assert held.held == [0, 0, 0] and held.age == [0, 0, 1]
    assert not held.offer(0, 10) and not held.offer(2, 8)   # a re-send, a reordered older one
    assert held.offer(1, 11)
    held.step_integrated(11)
    held.step_integrated(12)
    assert held.held == [2, 1, 2] and held.age == [2, 1, 3]
    held.restart(2012)   # a reset: nothing answering a state before it is taken
    assert not held.offer(0, 11) and held.offer(0, 2012)
