# The default benchmark on a 2-core CPU: 96×128 images, data + training within about 15 min.
name: default
image_height: 96
image_width: 128
id_images: 4000
ood_images: 800
epochs: 30
autoencoder_epochs: 16
inpainter_epochs: 10
inpainter_free_holes: 0.5  # share of training holes that are random ellipses, not segments
batch_size: 64
patience: 4
training_threads: 2
trials: 10
eval_images: null
