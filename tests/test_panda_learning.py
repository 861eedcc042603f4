"""SAC+HER on the sparse Panda reach: one epoch of the report's protocol on the CPU.

It trains on the closed-form Panda, which steps the MJX Panda's model to 3e-7 m over
scripted episodes (test_panda_analytic.py) and compiles and runs in under half the MJX
env's time here (190 s against 452 s on 2 cores)."""

from mjxher import TrainConfig
from mjxher.run import train


def test_her_reaches_90_percent_after_one_report_epoch(tmp_path):
    # The report's protocol and settings (future, k = 4), one epoch, 200 evaluation
    # episodes instead of 500 to keep the CPU time down. The report: 100% from epoch 1;
    # measured here 100%.
    config = TrainConfig(
        env="panda-reach-analytic", epochs=1, eval_episodes=200, out_dir=tmp_path,
        run_name="panda", checkpoint=False,
    )  # fmt: skip
    lines = []
    summary = train(config, print_fn=lines.append, tensorboard=False)
    print("\n".join(lines))
    assert summary["final_success_rate"] >= 0.9
