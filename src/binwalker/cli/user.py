"""The user commands, in the order `binwalker --help` lists them."""

from __future__ import annotations

from binwalker.cli import estimation, locomotion, manipulation, mission, perception, pick, robot
from binwalker.cli.common import Commands, add_group


def register(commands: Commands) -> None:
    robot.add_inspect(commands)
    robot.add_render(commands)
    mission.add_demo(commands)
    mission.add_run(commands)
    mission.add_benchmark(commands)
    mission.add_states(commands)

    train = add_group(commands, "train", "train a model (locomotion policy, detector)")
    locomotion.add_train(train, "locomotion", "train the locomotion policy (PPO)")
    perception.add_train_detector(train)

    locomotion.add_export(commands, "export", "export a locomotion checkpoint to ONNX/TorchScript")

    evaluate = add_group(commands, "eval", "evaluate a subsystem and print its metrics")
    robot.add_eval_cabinet(evaluate)
    locomotion.add_eval(evaluate, "locomotion", "evaluate the policy (500 Hz sim-to-sim)")
    perception.add_eval(
        evaluate, "perception", "recall, precision, position and axis errors on random scenes"
    )
    manipulation.add_eval_grasp(evaluate, "grasp", "real grasps, loading and unloading in sim")
    pick.add_eval_pick(evaluate, "pick", "picking in the mission loop on single-item scenes")
    estimation.add_eval(evaluate, "estimator", "state estimator vs truth on walking episodes")
    perception.add_eval_tag(evaluate, "tag", "station tag detection rate and pose error by range")

    bench = add_group(commands, "bench", "measure speeds")
    robot.add_bench_sim(bench)
    locomotion.add_bench_train(bench)
    perception.add_bench(bench)
    manipulation.add_bench_ik(bench, "ik", "mink IK speed and ground reach with/without base")

    dataset = add_group(commands, "dataset", "generate a synthetic dataset")
    perception.add_dataset(dataset)
