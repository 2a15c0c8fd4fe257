"""A thin Python client of dmask.v1.DMaskService (works with Debian's python3-grpcio).

The generated modules (dmask/v1/dmask_pb2*.py) are made by the build in
build/python; put that folder and this one on PYTHONPATH:

    PYTHONPATH=build/python:client/python python3 client/python/example.py --server HOST:PORT

Errors are grpc.RpcError with the server's code and message (e.g. NOT_FOUND,
INVALID_ARGUMENT naming the field).
"""

import grpc

from dmask.v1 import dmask_pb2, dmask_pb2_grpc

__all__ = ["DMaskClient", "dmask_pb2"]


class DMaskClient:
    """One channel to a dmask server. `token`: sent as 'authorization: Bearer <token>'."""

    def __init__(self, server, token=None, deadline=10.0, max_message_bytes=64 << 20):
        options = [
            ("grpc.max_receive_message_length", max_message_bytes),
            ("grpc.max_send_message_length", max_message_bytes),
        ]
        self._channel = grpc.insecure_channel(server, options=options)
        self._stub = dmask_pb2_grpc.DMaskServiceStub(self._channel)
        self._metadata = [("authorization", f"Bearer {token}")] if token else []
        self._deadline = deadline

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, method, request):
        return method(request, timeout=self._deadline, metadata=self._metadata)

    def info(self):
        return self._call(self._stub.GetServerInfo, dmask_pb2.GetServerInfoRequest())

    def list_models(self, category=""):
        """Every model (all pages), optionally of one category."""
        request = dmask_pb2.ListModelsRequest(category=category, page_size=1000)
        while True:
            page = self._call(self._stub.ListModels, request)
            yield from page.models
            if not page.next_page_token:
                return
            request.page_token = page.next_page_token

    def get_model(self, model_id):
        return self._call(self._stub.GetModel, dmask_pb2.GetModelRequest(id=model_id))

    def get_dmasks(self, model_id, bins=(), png=False):
        """D-masks of one model; `bins`: (azimuth, elevation) pairs, empty for all."""
        request = dmask_pb2.GetDMasksRequest(
            model_id=model_id,
            bins=[dmask_pb2.Bin(azimuth=a, elevation=e) for a, e in bins],
            encoding=dmask_pb2.PNG if png else dmask_pb2.PACKED,
        )
        return self._call(self._stub.GetDMasks, request)

    def retrieve(self, png_bytes, category="", top_k=5, exact=False):
        """Best CAD models and views for an object mask given as PNG bytes."""
        request = dmask_pb2.RetrieveRequest(
            mask=dmask_pb2.ObjectMask(png=png_bytes), category=category, top_k=top_k, exact=exact
        )
        return self._call(self._stub.Retrieve, request)

    def render(self, mesh_bytes, format, png=False):
        """The D-mask grid of an uploaded mesh (`format`: its file extension)."""
        request = dmask_pb2.RenderDMasksRequest(
            mesh=mesh_bytes, format=format, encoding=dmask_pb2.PNG if png else dmask_pb2.PACKED
        )
        return self._call(self._stub.RenderDMasks, request)

    def estimate_pose(self, image_bytes, mask_png_bytes, box=None, category="", cad_id="",
                      png=True, refine=False):
        """Azimuth and elevation bins of an object by the server's pose model.

        `image_bytes`: PNG or JPEG, or b"" for the pose from the mask alone (the CAD model's
        best D-mask view, no pose model needed; `method` "mask" in the reply);
        `mask_png_bytes`: the object's mask, the image's size;
        `box`: (x, y, width, height) in pixels, None for the mask's box. The reply carries
        the bins, stage 1's probabilities, the candidates with stage 2's scores, the CAD model
        and its D-mask at the answer (PNG unless png=False); with refine=True also the
        continuous angles (`refined`), by render and compare with the CAD model's mesh.
        """
        return self._call(self._stub.EstimatePose,
                          self._pose_request(image_bytes, mask_png_bytes, box, category, cad_id,
                                             png, refine))

    def estimate_poses(self, queries):
        """The batch form: `queries` are dicts of estimate_pose's arguments."""
        request = dmask_pb2.EstimatePosesRequest(
            queries=[self._pose_request(q["image_bytes"], q["mask_png_bytes"], q.get("box"),
                                        q.get("category", ""), q.get("cad_id", ""),
                                        q.get("png", True), q.get("refine", False))
                     for q in queries])
        return self._call(self._stub.EstimatePoses, request).estimates

    @staticmethod
    def _pose_request(image_bytes, mask_png_bytes, box, category, cad_id, png, refine):
        request = dmask_pb2.EstimatePoseRequest(
            image=image_bytes, mask=dmask_pb2.ObjectMask(png=mask_png_bytes), category=category,
            cad_id=cad_id, dmask_encoding=dmask_pb2.PNG if png else dmask_pb2.PACKED,
            refine=refine)
        if box is not None:
            x, y, width, height = box
            request.box.CopyFrom(dmask_pb2.Box(x=x, y=y, width=width, height=height))
        return request
