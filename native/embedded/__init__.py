"""The controller as a bare-metal image for Cortex-M under qemu-system-arm (docs/embedded.md)."""
