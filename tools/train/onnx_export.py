"""ONNX and TorchScript export of a trained network, in the form OpenCV 4.6 DNN reads."""
from __future__ import annotations

import io

import onnx
import torch
from onnx import numpy_helper

from ioct_nets import NetSpec

OPSET = 11  # OpenCV 4.6 reads opsets 11-13 reliably for these layers


def _inline_identity_initializers(model: onnx.ModelProto) -> None:
    """torch.onnx de-duplicates equal constants through Identity nodes, which OpenCV 4.6 cannot
    import; replace each such node by a copy of its initializer under the output name."""
    inits = {i.name: i for i in model.graph.initializer}
    keep = []
    for node in model.graph.node:
        if node.op_type == "Identity" and node.input[0] in inits:
            copy = numpy_helper.from_array(numpy_helper.to_array(inits[node.input[0]]), node.output[0])
            model.graph.initializer.append(copy)
        else:
            keep.append(node)
    del model.graph.node[:]
    model.graph.node.extend(keep)


def export_onnx(net: torch.nn.Module, spec: NetSpec, path: str) -> None:
    wrapped = net.eval()
    x = torch.zeros(1, 1, spec.input_height_px, spec.input_width_px)
    buffer = io.BytesIO()
    torch.onnx.export(wrapped, x, buffer, opset_version=OPSET, input_names=["image"],
                      output_names=["logits"], do_constant_folding=True)
    model = onnx.load_from_string(buffer.getvalue())
    _inline_identity_initializers(model)
    model.doc_string = f"ioct {spec.name} segmentation network; see host/models/{spec.name}.md"
    onnx.checker.check_model(model)
    onnx.save(model, path)


def export_torchscript(net: torch.nn.Module, spec: NetSpec, path: str) -> None:
    wrapped = net.eval()
    x = torch.zeros(1, 1, spec.input_height_px, spec.input_width_px)
    with torch.no_grad():
        traced = torch.jit.trace(wrapped, x)
    traced = torch.jit.freeze(traced)
    traced.save(path)
