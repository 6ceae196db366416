"""Tiny randomly initialised checkpoints of the real model architectures, written with
``save_pretrained`` the way a downloaded checkpoint folder looks, for the model plug-in
tests (no weights exist offline, and none are downloaded). Their outputs are meaningless;
their shapes, dtypes, files and loading paths are those of the real models."""

from __future__ import annotations

from pathlib import Path

from ego2robot.evaluation.offline_models import clip_tokenizer

SAM3_IMAGE_SIZE = 112  # 8 × 8 patches of 14 px
SAM3_HIDDEN = 128  # the tracker splits a hidden vector into 64-wide memory tokens: a multiple of 64, > 64


def depth_anything(folder: Path, metric: bool = False) -> Path:
    """A Depth Anything (DPT head on a DINOv2 backbone) of ~60 k parameters and its image
    processor (56-px input, multiple of 14, ImageNet normalisation) in ``folder``."""
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config, DPTImageProcessorPil

    torch.manual_seed(0)
    backbone = Dinov2Config(
        hidden_size=32,
        num_hidden_layers=4,
        num_attention_heads=2,
        intermediate_size=64,
        patch_size=14,
        image_size=56,
        out_indices=[1, 2, 3, 4],
        reshape_hidden_states=False,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        reassemble_hidden_size=32,
        neck_hidden_sizes=[8, 16, 32, 32],
        fusion_hidden_size=16,
        head_hidden_size=8,
        patch_size=14,
        depth_estimation_type="metric" if metric else "relative",
        max_depth=10,
    )
    DepthAnythingForDepthEstimation(config).save_pretrained(folder)
    DPTImageProcessorPil(
        size={"height": 56, "width": 56},
        keep_aspect_ratio=True,
        ensure_multiple_of=14,
        do_pad=False,
        image_mean=[0.485, 0.456, 0.406],
        image_std=[0.229, 0.224, 0.225],
    ).save_pretrained(folder)
    return folder


def sam3_video(folder: Path) -> Path:
    """A SAM 3 video model (detector + tracker, ~5 M parameters, 112-px input) and its
    processor in ``folder``, loadable as ``Sam3VideoModel`` and as ``Sam3TrackerVideoModel``
    like ``facebook/sam3``. Its detection thresholds are 0 so that the random detector
    reports objects, and the tracker's code path runs."""
    import torch
    from transformers import (
        Sam2VideoVideoProcessor,
        Sam3Config,
        Sam3DETRDecoderConfig,
        Sam3DETREncoderConfig,
        Sam3GeometryEncoderConfig,
        Sam3ImageProcessor,
        Sam3MaskDecoderConfig,
        Sam3TrackerVideoConfig,
        Sam3VideoConfig,
        Sam3VideoModel,
        Sam3VideoProcessor,
        Sam3VisionConfig,
        Sam3ViTConfig,
    )

    torch.manual_seed(0)
    size, hidden, grid = SAM3_IMAGE_SIZE, SAM3_HIDDEN, SAM3_IMAGE_SIZE // 14
    backbone = Sam3ViTConfig(
        hidden_size=hidden,
        num_hidden_layers=2,
        num_attention_heads=4,
        intermediate_size=64,
        image_size=size,
        patch_size=14,
        window_size=4,
        global_attn_indexes=[1],
    )
    scales = [4.0, 2.0, 1.0, 0.5]
    vision = Sam3VisionConfig(backbone_config=backbone, fpn_hidden_size=hidden, scale_factors=scales)
    text = {
        "vocab_size": 1000,
        "hidden_size": 32,
        "intermediate_size": 64,
        "projection_dim": hidden,
        "num_hidden_layers": 1,
        "num_attention_heads": 4,
        "max_position_embeddings": 32,
        "hidden_act": "gelu",
    }
    detector = Sam3Config(
        vision_config=vision,
        text_config=text,
        geometry_encoder_config=Sam3GeometryEncoderConfig(
            hidden_size=hidden,
            num_layers=1,
            num_attention_heads=4,
            intermediate_size=64,
            mask_fuser_hidden_size=hidden,
            mask_fuser_num_layers=1,
        ),
        detr_encoder_config=Sam3DETREncoderConfig(
            hidden_size=hidden, num_layers=1, num_attention_heads=4, intermediate_size=64
        ),
        detr_decoder_config=Sam3DETRDecoderConfig(
            hidden_size=hidden, num_layers=1, num_queries=2, num_attention_heads=4, intermediate_size=64
        ),
        mask_decoder_config=Sam3MaskDecoderConfig(hidden_size=hidden, num_upsampling_stages=3),
    )
    tracker_vision = Sam3VisionConfig(
        backbone_config=backbone,
        fpn_hidden_size=hidden,
        scale_factors=scales,
        backbone_feature_sizes=[[4 * grid] * 2, [2 * grid] * 2, [grid] * 2],
    )
    tracker = Sam3TrackerVideoConfig(
        vision_config=tracker_vision,
        prompt_encoder_config={"hidden_size": hidden, "image_size": size, "patch_size": 14},
        mask_decoder_config={
            "hidden_size": hidden,
            "mlp_dim": 64,
            "num_attention_heads": 4,
            "iou_head_hidden_dim": hidden,
        },
        memory_attention_hidden_size=hidden,
        memory_attention_num_layers=1,
        memory_attention_num_attention_heads=1,
        memory_attention_feed_forward_hidden_size=64,
        memory_attention_rope_feat_sizes=[grid, grid],
        memory_encoder_hidden_size=hidden,
        memory_encoder_output_channels=64,
        mask_downsampler_embed_dim=hidden,
        memory_fuser_embed_dim=hidden,
        memory_fuser_intermediate_dim=64,
        num_maskmem=2,
        image_size=size,
    )
    config = Sam3VideoConfig(
        detector_config=detector,
        tracker_config=tracker,
        low_res_mask_size=4 * grid,
        score_threshold_detection=0.0,
        new_det_thresh=0.0,
        hotstart_delay=2,
        hotstart_unmatch_thresh=1,
        hotstart_dup_thresh=1,
    )
    Sam3VideoModel(config).save_pretrained(folder)
    processor = Sam3VideoProcessor(
        image_processor=Sam3ImageProcessor(
            size={"height": size, "width": size}, mask_size={"height": 4 * grid, "width": 4 * grid}
        ),
        video_processor=Sam2VideoVideoProcessor(size={"height": size, "width": size}),
        tokenizer=clip_tokenizer(folder / "tokenizer_files"),
    )
    processor.save_pretrained(folder)
    return folder
