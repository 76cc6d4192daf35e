# Few images and epochs for tests and smoke runs (a few minutes end to end). The keys not
# listed keep parce_bench.profile.ProfileConfig's defaults.
name: quick
id_images: 480
ood_images: 96
novel_images: 24
epochs: 4
autoencoder_epochs: 4
inpainter_epochs: 2
batch_size: 32
patience: 2
training_threads: 1  # tests run one pytest worker per core
trials: 1
eval_images: 96
