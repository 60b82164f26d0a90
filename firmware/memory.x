/* Memory map of the Arm MPS2+ AN386 (Cortex-M4 with FPU), as QEMU's mps2-an386 models it:
 * 4 MiB of code SRAM at 0x0000_0000 (the ZBT SSRAM1, where QEMU's -kernel loads the
 * image) and 4 MiB of data SRAM at 0x2000_0000. The budgets of the firmware are far
 * smaller (flash <= 96 KiB: text + data; RAM <= 40 KiB: data + bss + the stack's measured
 * peak) and are checked by firmware/qemu-test.sh (`make firmware-test`) with `size` and
 * the runs' stack peaks, not by this file (docs/firmware.md, "Budgets").
 *
 * To retarget a real board, change these two lines (and nothing else in the linker
 * set-up): e.g. an STM32F405/F407 (1 MiB flash, 128 KiB SRAM):
 *   FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
 *   RAM   : ORIGIN = 0x20000000, LENGTH = 128K
 * docs/firmware.md lists the rest of a port (output stage, tick timer, e-stop input). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4096K
  RAM   : ORIGIN = 0x20000000, LENGTH = 4096K
}
