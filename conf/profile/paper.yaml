# The paper's image size (240×320) and 10 trials per scenario; slow on a CPU.
name: paper
image_height: 240
image_width: 320
id_images: 6000
ood_images: 1200
epochs: 50
autoencoder_epochs: 50
inpainter_epochs: 20
inpainter_free_holes: 0.5  # share of training holes that are random ellipses, not segments
batch_size: 128
patience: 5
training_threads: 2
trials: 10
eval_images: null
