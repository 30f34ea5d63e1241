# Training settings of the shipped models (epigraph_vo/models/MODEL_CARD.md): every key of
# TrainConfig (epigraph_vo/config.py). Motion-free node inputs (graph.node_features: residuals,
# network.inputs: residuals) on the paper's evaluation distribution: pairs 1, 5 and 10 frames
# apart, yaw up to 45 deg, 0.05-3.5 m per frame (standstill to 35 m/s at 10 Hz), a quarter of the
# pairs in the hand-held 6-DoF mode; plus SIFT matches of rendered turns-and-highway drives
# (data.cache, from `epigraph-vo render --route turns_highway` and `cache-pairs`, MODEL_CARD.md):
#   epigraph-vo render --out out/data/train_th101 --frames 320 --seed 101 --route turns_highway \
#     --exposure-jitter 0.05 --noise 1.0      (and --seed 102 into out/data/train_th102)
#   epigraph-vo cache-pairs --sequence out/data/train_th101/sequences/00 --spacing 0.1,0.5,1.0 \
#     --out out/data/train_cache/th101.npz    (and th102)
# Run: epigraph-vo train --config config/train.yaml --out runs/gcn3gat
#      [--set network.architecture=crossgraph]   (torchrun --nproc_per_node=N works the same)
seed: 7  # torch seed
epochs: 6  # passes over the training split
batch_size: 4  # graphs per step (per process under torchrun)
lr: 0.001  # Adam learning rate (0 leaves the weights as they start)
weight_decay: 0.0  # Adam weight decay
grad_clip: 1.0  # max gradient norm per step (0 = off)
device: auto  # auto | cpu | cuda | cuda:N (torchrun: cuda:LOCAL_RANK)
num_threads: 1  # torch CPU threads per process; 0 = torch's default
lambda_pose: 1.0  # lambda_P on L_q + L_td + L_ts
lambda_F: 1.0  # lambda_F on |E_pr - E_gt|_F
lambda_svd: 0.1  # lambda_SVD on (s1 - s2)^2 + s3^2
lambda_yaw: 1.0  # lambda_psi on the wrapped yaw error (radians)
lambda_inlier: 1.0  # nullspace head: weight of the inlier BCE
scale_loss: log  # L_ts: metres (the paper's | |t| - |t_gt| |) | log (| log |t| - log |t_gt| |: baselines from 0.05 to 35 m weigh alike)
init: ''  # checkpoint whose weights start the run (fine-tuning); empty = random
family: graph  # graph: the relational network (network, graph, data) | regressor: a CNN baseline on image pairs (regressor, images, data.val_fraction)
network:  # the network (stored in the checkpoint)
  architecture: gcn3gat  # gat2gcn | gcn3gat | gin_sumpool | crossgraph
  head: nullspace  # regression (the paper's q, t MLPs) | nullspace (weighted 8-point)
  in_features: 15  # node feature width: 6 = [x1_hat; x2_hat]; 9 with graph.extra_features; 15 with graph.node_features: residuals
  inputs: residuals  # coordinates (the backbone sees every column) | residuals (only x1_hat's position and the columns after [x1_hat; x2_hat]; E0 seeds the nullspace head) | fit (only the columns after [x1_hat; x2_hat]: each match's fit to E0 and E1 and its confidence; E0 seeds the nullspace head)
  hidden: 64  # feature width of every layer
  gat_heads: 4  # attention heads of the GAT layer (hidden must divide by it)
  context_tokens: 8  # crossgraph: learned global tokens of the cross-attention
  reweight_iterations: 3  # nullspace: Ranftl-style re-weighting passes after the first
graph:  # the epipolar graph it is trained on
  k: 6  # neighbours per node in image 1 (the paper's k)
  variant: knn  # knn | soft | mutual | radius (the paper's ablation)
  radius: 0.05  # radius variant: neighbourhood in normalized image-1 coordinates
  soft_sigma: 0.02  # soft variant: Gaussian width of edge weights (normalized coords)
  tau: 1.0  # Sampson threshold (normalized units^2) that keeps a node; 1 keeps every match, as the shipped models do (the paper's 1e-4 prunes: docs/NETWORK.md)
  e0_method: poselib  # eight_point (top-confidence matches) | ransac (short RANSAC) | poselib (LO-RANSAC, and E1 on the rest)
  e0_top: 64  # eight_point: number of highest-confidence matches used
  e0_iterations: 5000  # ransac: hypotheses drawn for E0; poselib: the cap of E0's and E1's LO-RANSAC (the shipped models trained at 5000; 1000 halves the graph's time for the same poses: docs/BENCHMARKS.md)
  min_nodes: 16  # fewer nodes after pruning triggers the documented fallback
  extra_features: false  # coordinates: append confidence and flow to the 6-D node features
  radius_max_neighbors: 32  # radius variant: cap on neighbours per node (bounds memory)
  e0_seed: 0  # ransac: seed of the minimal-sample draws (reproducible graphs)
  e0_pool: 256  # ransac: draw minimal samples from this many most confident matches (0 = all)
  e0_threshold_px: 1.0  # poselib: E0's and E1's inlier threshold (Sampson error, px)
  node_features: residuals  # coordinates ([x1_hat; x2_hat], the paper's) | residuals (motion-free fit to E0 and E1; needs e0_method: poselib)
data:  # training pairs
  pairs: 1600  # simulated pairs (train + validation); 0 = cached pairs only
  seed: 11  # simulator stream; < 1000, so that bench-pairs' streams (>= 1000) are never trained on
  cache: out/data/train_cache  # cached real pairs (.npz file or folder of shards); empty = none
  graph_cache: out/data/graph_cache  # folder keeping the built training graphs, reused by runs of the same data and graph settings (other architectures); empty = build in memory
  val_fraction: 0.2  # share held out for validation (the paper's 80/20 split)
  inlier_tau: 2.0e-05  # Sampson threshold of the inlier labels under the true E (normalized units^2: 1.7 px at f = 370 px)
  sim:  # the correspondence simulator
    mode: mixed  # kitti (car motion, street scene) | general (6-DoF, aerial/handheld) | mixed
    general_fraction: 0.25  # mixed mode: share of pairs drawn in the general 6-DoF mode
    image_size: [640, 192]  # width height in px
    intrinsics: []  # fx fy cx cy px; empty = KITTI 00's K scaled
    n_matches: 1000  # correspondences per pair (inliers + outliers)
    outlier_min: 0.0  # outlier ratio is drawn uniformly in [outlier_min, outlier_max]
    outlier_max: 0.9  # set both equal for a fixed ratio
    outlier_mix: [0.4, 0.3, 0.3]  # uniform near-miss repeated
    near_miss_px: [5.0, 40.0]  # near-miss offset range, px
    repeat_period_m: [1.5, 4.0]  # repeated-structure period
    pixel_noise_px: [0.5, 1.0]  # Gaussian sigma range, px
    spacings: [1, 5, 10]  # frame gaps d; kitti motion scales with d
    forward_m: [0.05, 3.5]  # kitti: forward travel per frame
    turn_prob: 0.4  # kitti: share of pairs taken in a turn
    yaw_rate_deg: [1.0, 9.0]  # kitti: yaw per frame in turns
    straight_yaw_deg: 0.3  # kitti: yaw std per frame on straights
    max_yaw_deg: 45.0  # kitti: cap on the yaw of one pair (keeps the views overlapping)
    pitch_roll_deg: 0.5  # kitti: std of pitch and roll per pair (suspension)
    camera_height_m: 1.65  # kitti: camera above the road (KITTI's)
    street_half_width_m: [4.0, 12.0]  # kitti: facade distance
    depth_m: [3.0, 80.0]  # depth range of scene points
    clutter_prob: 0.15  # kitti: share of points on occluders (cars, poles) before the facade
    general_rotation_deg: 30.0  # general: max rotation angle (random axis)
    general_baseline_m: [0.1, 2.0]  # general: |t| range
    conf_inlier: [5.0, 2.0]  # Beta(a, b) of inlier conf
    conf_outlier: [2.0, 4.0]  # Beta(a, b) of outlier conf
regressor:  # family regressor: the CNN
  architecture: posenet  # posenet | rpnet | rpnet_plus | diffposenet
  width: 16  # channels of the backbone's first stage, doubled at each of the next three (16: 0.3 M weights per branch)
  input_size: [192, 64]  # width height the two images are resized to, px
  beta: 1.0  # weight of the quaternion error against the translation error (PoseNet's beta)
  magnitude_weight: 1.0  # rpnet_plus: weight of the translation-magnitude error (m)
images:  # family regressor: its image pairs
  sequences: []  # KITTI-format sequence folders ROOT/sequences/XX with ROOT/poses/XX.txt
  spacings: [1, 5, 10]  # frame gaps of the pairs (the paper's 1, 5 and 10)
  max_pairs: 0  # training pairs kept, evenly spread (0 = all)
