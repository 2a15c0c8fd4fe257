#!/usr/bin/env python3
"""The Python client against a real server on loopback (run by ctest).

Needs DMASK_BINARY (the dmask binary) and PYTHONPATH with build/python and
client/python; makes its own small cache from assets/.
"""

import json
import os
import signal
import subprocess
import sys
import tempfile
import unittest

import grpc

from dmask_client import DMaskClient

DMASK = os.environ["DMASK_BINARY"]
ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "assets", "models")


class PythonClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.TemporaryDirectory()
        cache = os.path.join(cls.dir.name, "cache.dmask")
        subprocess.run([DMASK, "precompute", ASSETS, "--cache", cache, "--size", "64"],
                       check=True, capture_output=True)
        subprocess.run([DMASK, "index", "build", "--cache", cache], check=True,
                       capture_output=True)
        cls.server = subprocess.Popen(
            [DMASK, "serve", "--cache", cache, "--listen", "127.0.0.1:0", "--json"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        cls.address = json.loads(cls.server.stdout.readline())["listening"]

    @classmethod
    def tearDownClass(cls):
        cls.server.send_signal(signal.SIGTERM)
        cls.exit_code = cls.server.wait(timeout=30)
        cls.dir.cleanup()
        assert cls.exit_code == 0, cls.exit_code

    def test_every_call(self):
        with DMaskClient(self.address) as client:
            info = client.info()
            self.assertEqual(info.model_count, 2)
            self.assertEqual(list(info.categories), ["chair", "table"])
            models = list(client.list_models())
            self.assertEqual(len(models), 2)
            chairs = list(client.list_models(category="chair"))
            self.assertEqual([m.category for m in chairs], ["chair"])
            self.assertEqual(client.get_model(chairs[0].id).id, chairs[0].id)
            packed = client.get_dmasks(chairs[0].id)
            self.assertEqual(len(packed.masks), 45)
            self.assertEqual(len(packed.masks[0].data), 64 * 64 // 8)
            png = client.get_dmasks(chairs[0].id, bins=[(2, 1)], png=True)
            self.assertEqual(len(png.masks), 1)
            self.assertTrue(png.masks[0].data.startswith(b"\x89PNG"))
            result = client.retrieve(png.masks[0].data, category="chair")
            self.assertEqual(result.hits[0].model_id, chairs[0].id)
            self.assertEqual(result.hits[0].azimuth_bin, 2)
            mesh = open(os.path.join(ASSETS, "chair", "chair2.obj"), "rb").read()
            rendered = client.render(mesh, "obj")
            self.assertEqual(len(rendered.masks), 45)
            self.assertGreater(rendered.triangles, 0)

    def test_errors_keep_their_codes(self):
        with DMaskClient(self.address) as client:
            with self.assertRaises(grpc.RpcError) as missing:
                client.get_model("no such model")
            self.assertEqual(missing.exception.code(), grpc.StatusCode.NOT_FOUND)
            with self.assertRaises(grpc.RpcError) as bad:
                client.retrieve(b"not a png")
            self.assertEqual(bad.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
            self.assertIn("mask.png", bad.exception.details())

    def test_pose_calls_reach_the_server(self):
        # This server has no pose model (tests/server/pose_server_test.cc serves one): the
        # requests are built and answered with the server's reason.
        with DMaskClient(self.address) as client:
            mask = client.get_dmasks(client.get_model(list(client.list_models())[0].id).id,
                                     bins=[(0, 0)], png=True).masks[0].data
            for call in (lambda: client.estimate_pose(mask, mask, box=(0, 0, 64, 64), refine=True),
                         lambda: client.estimate_poses([{"image_bytes": mask,
                                                         "mask_png_bytes": mask}])):
                with self.assertRaises(grpc.RpcError) as refused:
                    call()
                self.assertEqual(refused.exception.code(), grpc.StatusCode.FAILED_PRECONDITION)
                self.assertIn("no pose model", refused.exception.details())

    def test_health_and_reflection_answer_generic_tools(self):
        # Hand-encoded protobuf, as a generic tool would send without dmask's stubs.
        channel = grpc.insecure_channel(self.address)
        check = channel.unary_unary("/grpc.health.v1.Health/Check")
        self.assertEqual(check(b"", timeout=10), b"\x08\x01")  # status: SERVING
        reflection = channel.stream_stream(
            "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo")
        replies = list(reflection(iter([b"\x3a\x00"]), timeout=10))  # list_services: ""
        self.assertTrue(any(b"dmask.v1.DMaskService" in reply for reply in replies), replies)
        channel.close()

    def test_example_script_runs(self):
        example = os.path.join(os.path.dirname(__file__), "..", "..", "client", "python",
                               "example.py")
        out = subprocess.run([sys.executable, example, "--server", self.address], check=True,
                             capture_output=True, text=True).stdout
        self.assertIn("2 models", out)
        self.assertIn("45 D-masks", out)


if __name__ == "__main__":
    unittest.main()
