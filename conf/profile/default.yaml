# The default benchmark on a 2-core CPU: 48×64 images. Every value is
# parce_bench.profile.ProfileConfig's default; a profile file lists only what it changes.
name: default
