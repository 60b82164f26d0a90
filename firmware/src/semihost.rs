//! The QEMU board's link to the host, by Arm semihosting (`bkpt 0xAB`): the command
//! line, reading a file, writing standard output, exiting with a status, and the two
//! marker functions the instruction counter looks for. The only `unsafe` code of the
//! firmware is here: each call hands the host a parameter block by address.
#![allow(unsafe_code)]

use cortex_m_semihosting::{nr, syscall1};

/// `SYS_EXIT_EXTENDED`: exit with a reason and a status code.
const SYS_EXIT_EXTENDED: usize = 0x20;
/// `ADP_Stopped_ApplicationExit`: the program ended by itself.
const ADP_STOPPED_APPLICATION_EXIT: usize = 0x2_0026;

/// Why a file could not be read whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileError {
    /// The name does not fit the name buffer (bytes).
    NameTooLong(usize),
    /// The host could not open it.
    Open,
    /// The host could not tell its length.
    Length,
    /// It is larger than the buffer (its length in bytes).
    TooLarge(usize),
    /// The host delivered fewer bytes than the file's length.
    Read,
}

impl core::fmt::Display for FileError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FileError::NameTooLong(n) => write!(f, "file name of {n} bytes is too long"),
            FileError::Open => f.write_str("cannot open the file"),
            FileError::Length => f.write_str("cannot tell the file's length"),
            FileError::TooLarge(n) => write!(f, "{n} bytes: larger than the pattern buffer"),
            FileError::Read => f.write_str("short read"),
        }
    }
}

/// The command line QEMU was given (`-semihosting-config ...,arg=A,arg=B`: "A B"; with
/// no `arg=`, the kernel's file name), or `None` if the host has none.
pub fn cmdline(buf: &mut [u8]) -> Option<&[u8]> {
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: the block points at `buf` with its true length; the host writes at most
    // that many bytes there and the length used into block[1].
    let r = unsafe { syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize) };
    if r != 0 {
        return None;
    }
    let n = core::hint::black_box(&mut block)[1].min(buf.len());
    buf.get(..n)
}

/// Reads the host file `name` whole into `buf`; returns the bytes read.
pub fn read_file<'b>(name: &[u8], buf: &'b mut [u8]) -> Result<&'b [u8], FileError> {
    let mut cname = [0u8; 256];
    let Some(dst) = cname.get_mut(..name.len()) else {
        return Err(FileError::NameTooLong(name.len()));
    };
    if name.len() >= 256 {
        return Err(FileError::NameTooLong(name.len()));
    }
    dst.copy_from_slice(name);
    let open = [cname.as_ptr() as usize, nr::open::R_BINARY, name.len()];
    // SAFETY: the block holds a NUL-terminated name and its length; nothing is written.
    let fd = unsafe { syscall1(nr::OPEN, open.as_ptr() as usize) };
    if fd == usize::MAX {
        return Err(FileError::Open);
    }
    let result = (|| {
        let handle = [fd];
        // SAFETY: a handle the host gave; nothing is written.
        let len = unsafe { syscall1(nr::FLEN, handle.as_ptr() as usize) };
        if len == usize::MAX {
            return Err(FileError::Length);
        }
        if len > buf.len() {
            return Err(FileError::TooLarge(len));
        }
        let read = [fd, buf.as_mut_ptr() as usize, len];
        // SAFETY: the host writes at most `len` <= buf.len() bytes into `buf`.
        let left = unsafe { syscall1(nr::READ, read.as_ptr() as usize) };
        if left != 0 {
            return Err(FileError::Read);
        }
        Ok(len)
    })();
    let handle = [fd];
    // SAFETY: closes the handle opened above; nothing is written.
    unsafe { syscall1(nr::CLOSE, handle.as_ptr() as usize) };
    let n = result?;
    buf.get(..n).ok_or(FileError::Read)
}

/// Standard output of the host.
pub struct Stdout(Option<cortex_m_semihosting::hio::HostStream>);

impl core::fmt::Debug for Stdout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(if self.0.is_some() {
            "Stdout(open)"
        } else {
            "Stdout(closed)"
        })
    }
}

impl Stdout {
    /// Opens it (a closed one drops what is written: the firmware still runs).
    pub fn open() -> Self {
        Stdout(cortex_m_semihosting::hio::hstdout().ok())
    }

    /// Writes all of `bytes`.
    pub fn write(&mut self, bytes: &[u8]) {
        if let Some(s) = self.0.as_mut() {
            let _ = s.write_all(bytes);
        }
    }
}

/// Ends the QEMU run: `qemu-system-arm` exits with `code`.
pub fn exit(code: u32) -> ! {
    let block = [ADP_STOPPED_APPLICATION_EXIT, code as usize];
    loop {
        // SAFETY: the block holds the reason and the code; nothing is written.
        unsafe { syscall1(SYS_EXIT_EXTENDED, block.as_ptr() as usize) };
    }
}

// The markers' bodies differ (1 to 4 `nop`s) so that no pass merges them, and an `asm!`
// block is never removed as dead code: each marker keeps its own address.

/// Executed just before the code being measured (found by name by the instruction
/// counter, `firmware/insncount.sh`).
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_begin() {
    // SAFETY: a no-op instruction.
    unsafe { core::arch::asm!("nop", options(nomem, nostack, preserves_flags)) };
}

/// Executed just after the code being measured.
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_end() {
    // SAFETY: no-op instructions.
    unsafe { core::arch::asm!("nop", "nop", options(nomem, nostack, preserves_flags)) };
}

/// Marks the start of one measured knee step.
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_knee_begin() {
    // SAFETY: no-op instructions.
    unsafe {
        core::arch::asm!(
            "nop",
            "nop",
            "nop",
            options(nomem, nostack, preserves_flags)
        )
    };
}

/// Marks the end of one measured knee step.
#[no_mangle]
#[inline(never)]
pub extern "C" fn marker_knee_end() {
    // SAFETY: no-op instructions.
    unsafe {
        core::arch::asm!(
            "nop",
            "nop",
            "nop",
            "nop",
            options(nomem, nostack, preserves_flags)
        )
    };
}

extern "C" {
    /// The top of the stack (cortex-m-rt's `link.x`).
    static _stack_start: u32;
    /// The lowest address the stack may reach (the end of .bss and .data).
    static _stack_end: u32;
}

/// The deepest the stack has been since reset (bytes): cortex-m-rt's `paint-stack`
/// fills the stack region with `0xCCCC_CCCC` before `main`; the lowest word no longer
/// holding it marks the peak (a word pushed with that exact value would be missed, so
/// this is a lower bound by at most a few words).
pub fn stack_peak_bytes() -> usize {
    // Only the addresses of the linker symbols are taken.
    let (top, bottom) = (
        core::ptr::addr_of!(_stack_start) as usize,
        core::ptr::addr_of!(_stack_end) as usize,
    );
    let mut a = bottom.next_multiple_of(4);
    while a < top {
        // SAFETY: an aligned word of RAM between the two linker symbols.
        let v = unsafe { core::ptr::read_volatile(a as *const u32) };
        if v != cortex_m_rt::STACK_PAINT_VALUE {
            break;
        }
        a += 4;
    }
    top - a
}
