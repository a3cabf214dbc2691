#!/usr/bin/env python3
"""lane_py from Python: observation shapes and dtypes, determinism, the scripted demonstrator
reaching the goal (terminated) and the time limit (truncated), render(), errors as Python
exceptions, and the record reader over a database written by `lane-env demos`, replayed step for
step in lane_py.

Run with PYTHONPATH=<build>/lib (ctest: lane_py_test); LANE_BIN names the directory holding
lane-env (default <repo>/build/bin).
"""
import os
import pathlib
import sqlite3
import subprocess
import tempfile
import unittest

import numpy as np

import lane_py

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
CONFIG = os.path.join(ROOT, "configs", "reach.yaml")
LANE_BIN = os.environ.get("LANE_BIN", os.path.join(ROOT, "build", "bin"))


class EnvTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.env = lane_py.Env("reach", config=CONFIG)

    @classmethod
    def tearDownClass(cls):
        cls.env.close()

    def test_spaces(self):
        env = self.env
        self.assertEqual(env.task, "reach")
        self.assertEqual(env.action_shape, (7,))
        np.testing.assert_array_equal(env.action_low, -np.ones(7, np.float32))
        np.testing.assert_array_equal(env.action_high, np.ones(7, np.float32))
        self.assertEqual(env.control_hz, 5)  # configs/reach.yaml
        self.assertGreater(env.max_episode_steps, 0)
        s = env.image_size
        self.assertEqual(env.observation_shapes["agentview_image"], (s, s, 3))
        self.assertEqual(env.observation_shapes["robot0_eye_in_hand_image"], (s, s, 3))
        self.assertEqual(env.observation_shapes["proprio"], (8,))  # env.proprio: pose
        self.assertEqual([p[0] for p in env.proprio_layout],
                         ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_width"])
        self.assertIn("policy_hz: 5", env.config_yaml)

    def test_observation_shapes_and_dtypes(self):
        obs, info = self.env.reset(seed=1)
        self.assertEqual(info["seed"], 1)
        self.assertEqual(set(obs), set(self.env.observation_shapes))
        for key, shape in self.env.observation_shapes.items():
            self.assertEqual(obs[key].shape, shape, key)
        for key in ("agentview_image", "robot0_eye_in_hand_image"):
            self.assertEqual(obs[key].dtype, np.uint8)
            self.assertGreater(obs[key].std(), 1.0, key + " is blank")
        self.assertEqual(obs["proprio"].dtype, np.float32)
        np.testing.assert_array_equal(obs["robot0_eef_pos"], obs["proprio"][:3])
        self.assertAlmostEqual(float(np.linalg.norm(obs["robot0_eef_quat"])), 1.0, places=4)
        obs2, r, terminated, truncated, info = self.env.step(np.zeros(7, np.float32))
        self.assertEqual(obs2["agentview_image"].shape, obs["agentview_image"].shape)
        self.assertIsInstance(r, float)
        self.assertEqual(r, -1.0)  # r_live
        self.assertFalse(terminated or truncated)
        self.assertEqual((info["success"], info["clamped"], info["step"]), (False, 0, 1))

    def test_same_seed_same_observations(self):
        a, _ = self.env.reset(seed=7)
        a1 = self.env.step([0.5, 0, -0.5, 0, 0, 0.2, 1])[0]
        b, _ = self.env.reset(seed=7)
        b1 = self.env.step([0.5, 0, -0.5, 0, 0, 0.2, 1])[0]
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], key)
            np.testing.assert_array_equal(a1[key], b1[key], key)
        c, _ = self.env.reset(seed=8)  # another target
        self.assertFalse(np.array_equal(a["agentview_image"], c["agentview_image"]))
        # Without a seed: the previous one + 1.
        self.assertEqual(self.env.reset()[1]["seed"], 9)

    def test_render_is_the_front_camera(self):
        obs, _ = self.env.reset(seed=2)
        frame = self.env.render()
        self.assertEqual(frame.shape, (self.env.image_size, self.env.image_size, 3))
        self.assertEqual(frame.dtype, np.uint8)
        np.testing.assert_array_equal(frame, obs["agentview_image"])
        obs, *_ = self.env.step(np.array([1, 0, 0, 0, 0, 0, 0], np.float32))
        np.testing.assert_array_equal(self.env.render(), obs["agentview_image"])

    def test_scripted_demonstrator_reaches_the_goal(self):
        env, policy = self.env, lane_py.ScriptedPolicy("reach")
        obs, _ = env.reset(seed=3)
        policy.reset(3)
        for k in range(1, env.max_episode_steps + 1):
            a = policy.act(env)
            self.assertEqual((a.shape, a.dtype), ((7,), np.float32))
            obs, r, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                break
        self.assertTrue(terminated, "scripted reach did not reach the target")
        self.assertFalse(truncated)
        self.assertTrue(info["success"])
        self.assertEqual(r, 100.0)  # r_done
        self.assertLess(k, env.max_episode_steps)
        goal = env.true_state()["goal"]
        self.assertLess(np.linalg.norm(env.true_state()["tool_pos"] - goal), 0.1)
        with self.assertRaises(RuntimeError):  # the episode is over
            env.step(np.zeros(7))

    def test_time_limit_truncates(self):
        with lane_py.Env("reach", config=CONFIG, overrides={"max_steps": 4}, render=False) as env:
            self.assertEqual(env.max_episode_steps, 4)
            self.assertNotIn("agentview_image", env.observation_shapes)
            obs, _ = env.reset(seed=0)
            self.assertEqual(set(obs), {"proprio", "robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_width"})
            for k in range(1, 5):
                obs, r, terminated, truncated, info = env.step(np.zeros(7, np.float32))
                self.assertFalse(terminated)
                self.assertEqual(truncated, k == 4)
            self.assertFalse(info["success"])
            with self.assertRaises(RuntimeError):
                env.render()  # no cameras
        with self.assertRaises(RuntimeError):
            env.reset()  # closed

    def test_from_run_builds_the_env_as_the_runs_actors(self):
        # A run directory as `lane train` writes it: the config copy and the --set overrides (the
        # learner's line is another service's, skipped here as the actors skip it).
        with tempfile.TemporaryDirectory() as run:
            with open(CONFIG) as src, open(os.path.join(run, "config.yaml"), "w") as dst:
                dst.write(src.read())
            with open(os.path.join(run, "overrides.txt"), "w") as f:
                f.write("env.task=reach\nenv.max_steps=17\nenv.policy_hz=10\nlearner.hidden=64\n\n")
            with lane_py.Env.from_run(run, render=False) as env:
                self.assertEqual(env.task, "reach")
                self.assertEqual(env.max_episode_steps, 17)
                self.assertEqual(env.control_hz, 10)
                direct = lane_py.Env(config=os.path.join(run, "config.yaml"), render=False,
                                     overrides=["env.task=reach", "env.max_steps=17", "env.policy_hz=10"])
                self.assertEqual(env.config_yaml, direct.config_yaml)
                direct.close()
            # Without overrides.txt: the config alone (reach.yaml's 5 Hz).
            os.remove(os.path.join(run, "overrides.txt"))
            with lane_py.Env.from_run(run, render=False) as env:
                self.assertEqual(env.control_hz, 5)
            with self.assertRaisesRegex(lane_py.ConfigError, "not a run directory"):
                lane_py.Env.from_run(os.path.join(run, "nope"))

    def test_bad_inputs_raise(self):
        env = self.env
        env.reset(seed=0)
        with self.assertRaisesRegex(ValueError, r"shape \(7,\)"):
            env.step(np.zeros(6, np.float32))
        with self.assertRaises(ValueError):
            env.step(np.zeros((1, 7), np.float32))
        with self.assertRaises(TypeError):
            env.step("left")
        # NaN and out-of-range entries are sanitized and counted, not fatal.
        _, _, _, _, info = env.step([np.nan, 5, 0, 0, 0, 0, -7])
        self.assertEqual(info["clamped"], 3)
        with self.assertRaisesRegex(lane_py.ConfigError, "nosuchtask"):
            lane_py.Env("nosuchtask")
        self.assertTrue(issubclass(lane_py.ConfigError, ValueError))
        with self.assertRaisesRegex(ValueError, "env.nokey"):
            lane_py.Env("reach", overrides=["env.nokey=1"], render=False)
        with self.assertRaisesRegex(ValueError, "out of range"):
            lane_py.Env("reach", overrides={"image_size": 5}, render=False)
        with self.assertRaisesRegex(ValueError, "cannot be read"):
            lane_py.Env("reach", config=os.path.join(ROOT, "configs", "no_such_file.yaml"))
        with self.assertRaisesRegex(ValueError, "no_such.urdf"):  # EnvError of a config value
            lane_py.Env("reach", overrides={"robot_urdf": "/no_such.urdf"}, render=False)
        with self.assertRaisesRegex(ValueError, "nosuchtask"):
            lane_py.ScriptedPolicy("nosuchtask")
        with self.assertRaisesRegex(ValueError, "lift"):
            lane_py.ScriptedPolicy("lift").act(env)  # a lift demonstrator on reach
        fresh = lane_py.make("reach", render=False)
        with self.assertRaises(RuntimeError):
            fresh.step(np.zeros(7))  # before reset
        with self.assertRaises(RuntimeError):
            lane_py.ScriptedPolicy("reach").act(fresh)


class RecordReaderTest(unittest.TestCase):
    def test_reads_recorded_demos_and_replays_them(self):
        with tempfile.TemporaryDirectory() as tmp:
            db = os.path.join(tmp, "demos.db")
            subprocess.run([os.path.join(LANE_BIN, "lane-env"), "demos", "--config", CONFIG, "-n", "1",
                            "--out", db, "--log-level", "warn"], check=True, stdout=subprocess.DEVNULL)
            reader = lane_py.RecordReader(db)
            n = len(reader)
            self.assertGreater(n, 1)
            self.assertEqual(reader.count(demos_only=True), n)
            records = lane_py.read_records(db, demos_only=True)
            self.assertEqual(len(records), n)
            self.assertEqual([r["step"] for r in records], list(range(n)))
            self.assertEqual(len(list(reader)), n)  # the iterator, in chunks
            self.assertEqual(len(reader.records(limit=2, after_id=records[0]["id"])), 2)
            for r in records:
                self.assertTrue(r["is_demo"])
                self.assertEqual(r["task"], "reach")
                self.assertEqual(r["policy_version"], -1)
                self.assertEqual((r["action"].shape, r["action"].dtype), ((7,), np.float32))
                self.assertEqual((r["images"].shape, r["images"].dtype), ((2, 64, 64, 3), np.uint8))
                self.assertEqual((r["proprio"].shape, r["proprio"].dtype), ((8,), np.float32))
            self.assertTrue(records[-1]["terminal"] and not records[-1]["truncated"])
            self.assertFalse(any(r["terminal"] for r in records[:-1]))

            (ep,) = lane_py.episodes(db)
            self.assertTrue(ep["is_demo"] and ep["success"] and ep["complete"])
            self.assertEqual(ep["length"], n - 1)
            self.assertEqual(ep["images"].shape, (n, 2, 64, 64, 3))
            self.assertEqual(ep["proprio"].shape, (n, 8))
            self.assertEqual(ep["actions"].shape, (n, 7))
            self.assertEqual(ep["rewards"].shape, (n,))
            self.assertEqual(ep["terminal"].dtype, np.bool_)
            np.testing.assert_array_equal(ep["steps"], np.arange(n))
            np.testing.assert_array_equal(ep["images"][-1], records[-1]["images"])

            # lane-env demos' first seed is 0: lane_py replays the same episode exactly.
            with lane_py.Env("reach", config=CONFIG) as env:
                obs, _ = env.reset(seed=0)
                policy = lane_py.ScriptedPolicy("reach")
                policy.reset(0)
                np.testing.assert_array_equal(obs["agentview_image"], ep["images"][0, 0])
                np.testing.assert_array_equal(obs["robot0_eye_in_hand_image"], ep["images"][0, 1])
                for k in range(1, n):
                    a = policy.act(env)
                    np.testing.assert_array_equal(a, ep["actions"][k])
                    obs, r, terminated, truncated, _ = env.step(a)
                    np.testing.assert_array_equal(obs["proprio"], ep["proprio"][k])
                    self.assertEqual((r, terminated), (ep["rewards"][k], ep["terminal"][k]))
                np.testing.assert_array_equal(obs["agentview_image"], ep["images"][-1, 0])
            reader.close()
            with self.assertRaises(RuntimeError):
                reader.count()

    def test_refuses_what_is_not_a_record_db(self):
        with tempfile.TemporaryDirectory() as tmp:
            missing = os.path.join(tmp, "missing.db")
            with self.assertRaisesRegex(ValueError, "does not exist"):
                lane_py.RecordReader(missing)
            self.assertFalse(os.path.exists(missing))  # not created
            other = os.path.join(tmp, "other.db")
            with sqlite3.connect(other) as c:
                c.execute("CREATE TABLE t(x)")
            before = pathlib.Path(other).read_bytes()
            with self.assertRaisesRegex(ValueError, "no records table"):
                lane_py.read_records(other)
            self.assertEqual(pathlib.Path(other).read_bytes(), before)  # left as it was


if __name__ == "__main__":
    unittest.main(verbosity=2)
