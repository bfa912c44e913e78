classes:
- bottle
- crushed_bottle
- can
- cup
onnx: litter_seg.onnx
input_hw:
- 256
- 320
train_imgsz: 320
normalise: rgb/255, letterbox pad 114, centred
conf_threshold: 0.35
iou_threshold: 0.5
mask_threshold: 0.5
