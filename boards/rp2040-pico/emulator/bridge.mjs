#!/usr/bin/env node
// The vine board firmware (boards/rp2040-pico) running in the rp2040js
// emulator, its USB CDC serial port on a pseudo-terminal, so the ordinary
// host commands talk to it:
//
//   node boards/rp2040-pico/emulator/bridge.mjs FIRMWARE.elf
//   vine status --device serial:/dev/pts/N      (the path it prints)
//
// What it is, and what it is not (see README.md beside this file):
//
// - The chip: rp2040js with the RP2040 B1 boot ROM (bootrom/), the release
//   ELF's PT_LOAD segments at their load addresses in flash, PC at the
//   flash's start (the second-stage boot loader).
// - Time: the emulated clock is held to the wall clock, never ahead of it
//   (see "Time" in README.md). The bridge reports the rate it kept.
// - The rig: a plant of five geared DC motors with push-pull quadrature
//   encoders and two regulated pressure channels with transducers, wired
//   to the pins of src/pins.rs. It reads what the firmware drives (PWM
//   compare values, direction and vent pins) and drives what the firmware
//   reads (encoder edges into the PIO, ADC codes).
// - The PIO: rp2040js runs the PIO blocks on a timer of their own,
//   unrelated to the core's clock; here they run on the core's clock (one
//   PIO cycle per core cycle, brought up to date whenever the core touches
//   a PIO register or the rig changes a pin), so the encoder program sees
//   every edge and answers a read as the chip would.
// - The host side of USB: rp2040js's CDC host hands an armed OUT buffer
//   back at once, empty or not; here it stays armed until the host has
//   bytes for it (see Port).
//
// Output: the pseudo-terminal's path alone on stdout once the device has
// enumerated and run 300 ms; messages on stderr; at exit (SIGINT, SIGTERM)
// a summary line on stderr and its JSON twin. Exit 0 when stopped, 1 when
// the firmware stopped (a panic's breakpoint, the hardware watchdog) or
// the emulation did, 2 for bad arguments or files.

import { spawn } from 'node:child_process';
import { createHash } from 'node:crypto';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

import { ConsoleLogger, LogLevel, Simulator, USBCDC } from 'rp2040js';

const HERE = path.dirname(fileURLToPath(import.meta.url));

// ----- arguments -----------------------------------------------------------

const USAGE = 'usage: node bridge.mjs FIRMWARE.elf [--stats-every SECONDS] [--xip-miss-cycles N]';

/** User text in a message: escaped, quoted, cut to 120 characters. */
function quoted(text) {
  const t = String(text);
  return JSON.stringify(t.length > 120 ? `${t.slice(0, 120)}...` : t);
}

/** A one-line error and exit code 2 (bad arguments or files). */
function refuse(message) {
  process.stderr.write(`vine-emulator: ${message}\n`);
  process.exit(2);
}

function parseArgs(argv) {
  const args = { elf: null, statsEvery: 0, xipMissCycles: 0 };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '--stats-every') {
      const v = argv[++i];
      const n = Number(v);
      if (v === undefined || !Number.isFinite(n) || n < 0.1 || n > 3600) {
        refuse(`--stats-every ${quoted(v ?? '')}: allowed 0.1 to 3600 (seconds of wall time)`);
      }
      args.statsEvery = n;
    } else if (a === '--xip-miss-cycles') {
      const v = argv[++i];
      const n = Number(v);
      if (v === undefined || !Number.isInteger(n) || n < 0 || n > 1000) {
        refuse(`--xip-miss-cycles ${quoted(v ?? '')}: allowed a whole number from 0 to 1000 (core cycles)`);
      }
      args.xipMissCycles = n;
    } else if (a === '-h' || a === '--help') {
      process.stdout.write(`${USAGE}\n`);
      process.exit(0);
    } else if (a.startsWith('-')) {
      refuse(`option ${quoted(a)}: allowed --stats-every, --xip-miss-cycles; ${USAGE}`);
    } else if (args.elf === null) {
      args.elf = a;
    } else {
      refuse(`one firmware file is allowed, got a second: ${quoted(a)}`);
    }
  }
  if (args.elf === null) refuse(USAGE);
  return args;
}

const WHY = { ENOENT: 'no such file', EACCES: 'permission denied', EISDIR: 'is a directory', ELOOP: 'too many links' };

/**
 * The bytes of `file`, a regular file of at most `max` bytes (checked
 * before it is read), or a one-line refusal naming it.
 */
function readRegular(file, what, max) {
  let st;
  try {
    st = fs.statSync(file);
  } catch (e) {
    refuse(`${what} ${quoted(file)}: ${WHY[e.code] ?? e.code ?? e.message}`);
  }
  if (st.isDirectory()) refuse(`${what} ${quoted(file)}: is a directory`);
  if (!st.isFile()) refuse(`${what} ${quoted(file)}: not a regular file`);
  if (st.size > max) refuse(`${what} ${quoted(file)}: ${st.size} bytes; allowed at most ${max}`);
  try {
    return fs.readFileSync(file);
  } catch (e) {
    refuse(`${what} ${quoted(file)}: ${WHY[e.code] ?? e.code ?? e.message}`);
  }
}

// ----- the boot ROM --------------------------------------------------------

/** SHA-256 of bootrom/B1.ts as taken from its source (see bootrom/README.md). */
export const BOOTROM_SHA256 = '99f8a1f813ce3aa9415884de3fb6c5b962d3c6fa0394b05413ad3c7b3c39ec62';

/** The 16 KiB B1 boot ROM as 4096 words, from the verbatim bootrom/B1.ts. */
export function loadBootrom(file = path.join(HERE, 'bootrom', 'B1.ts')) {
  const text = readRegular(file, 'boot ROM', 1 << 20);
  const sha = createHash('sha256').update(text).digest('hex');
  if (sha !== BOOTROM_SHA256) {
    refuse(`boot ROM ${quoted(file)}: SHA-256 ${sha}, expected ${BOOTROM_SHA256} (the file taken from its source)`);
  }
  const body = text.toString('latin1').split('new Uint32Array([')[1] ?? '';
  const words = [...body.matchAll(/0x([0-9a-f]{8})/g)].map((m) => parseInt(m[1], 16));
  if (words.length !== 4096) refuse(`boot ROM ${quoted(file)}: ${words.length} words, expected 4096 (16 KiB)`);
  return new Uint32Array(words);
}

// ----- the firmware ----------------------------------------------------------

export const FLASH_START = 0x10000000;
export const FLASH_SIZE = 2 * 1024 * 1024;

/**
 * The flash image of an ELF32 (little-endian, ARM) file: every PT_LOAD
 * segment with bytes in the file, at its load (physical) address, which
 * must lie in the Pico's 2 MiB of flash. Returns [offset, bytes] pairs.
 */
export function flashSegments(elf, name) {
  const bad = (why) => refuse(`firmware ${quoted(name)}: ${why}`);
  if (elf.length < 52 || elf.readUInt32BE(0) !== 0x7f454c46) bad('not an ELF file');
  if (elf[4] !== 1 || elf[5] !== 1) bad('not a 32-bit little-endian ELF (build for thumbv6m-none-eabi)');
  if (elf.readUInt16LE(18) !== 40) bad(`machine ${elf.readUInt16LE(18)}, expected 40 (ARM)`);
  const phoff = elf.readUInt32LE(28);
  const phentsize = elf.readUInt16LE(42);
  const phnum = elf.readUInt16LE(44);
  if (phentsize < 32 || phoff + phnum * phentsize > elf.length) bad('program headers past the end of the file');
  const out = [];
  for (let i = 0; i < phnum; i++) {
    const o = phoff + i * phentsize;
    if (elf.readUInt32LE(o) !== 1) continue; // PT_LOAD only
    const offset = elf.readUInt32LE(o + 4);
    const paddr = elf.readUInt32LE(o + 12);
    const filesz = elf.readUInt32LE(o + 16);
    if (filesz === 0) continue; // .bss: zeroed by the start-up code
    if (offset + filesz > elf.length) bad(`segment ${i} past the end of the file`);
    if (paddr < FLASH_START || paddr + filesz > FLASH_START + FLASH_SIZE) {
      bad(`segment ${i} loads at 0x${paddr.toString(16)}, outside the 2 MiB flash at 0x10000000`);
    }
    out.push([paddr - FLASH_START, elf.subarray(offset, offset + filesz)]);
  }
  if (!out.some(([off]) => off === 0)) bad('no segment at 0x10000000 (the second-stage boot loader)');
  return out;
}

/**
 * The address of the first function symbol (STT_FUNC) of an ELF32 file
 * whose name holds every one of `parts`, Thumb bit cleared; null if none.
 */
export function findFunction(elf, parts) {
  const shoff = elf.readUInt32LE(32);
  const shentsize = elf.readUInt16LE(46);
  const shnum = elf.readUInt16LE(48);
  if (shoff === 0 || shentsize < 40 || shoff + shnum * shentsize > elf.length) return null;
  for (let i = 0; i < shnum; i++) {
    const sh = shoff + i * shentsize;
    if (elf.readUInt32LE(sh + 4) !== 2) continue; // SHT_SYMTAB
    const [off, size, link] = [elf.readUInt32LE(sh + 16), elf.readUInt32LE(sh + 20), elf.readUInt32LE(sh + 24)];
    const strSh = shoff + link * shentsize;
    const strOff = elf.readUInt32LE(strSh + 16);
    const strEnd = strOff + elf.readUInt32LE(strSh + 20);
    if (off + size > elf.length || strEnd > elf.length) return null;
    for (let e = off; e + 16 <= off + size; e += 16) {
      if ((elf[e + 12] & 0xf) !== 2) continue; // STT_FUNC
      const nameOff = strOff + elf.readUInt32LE(e);
      const nameEnd = elf.indexOf(0, nameOff);
      if (nameEnd < 0 || nameEnd > strEnd) continue;
      const name = elf.toString('latin1', nameOff, nameEnd);
      if (parts.every((p) => name.includes(p))) return elf.readUInt32LE(e + 4) & ~1;
    }
  }
  return null;
}

// ----- the rig ------------------------------------------------------------------

/** GPIO function select of a pin given to its PWM slice. */
const FUNCTION_PWM = 4;

/**
 * The reels as src/pins.rs wires them: PWM slice (channel A) and pin,
 * direction pin, encoder A pin (B is the next GPIO).
 */
export const REELS = [
  { name: 'tendon-a', slice: 5, pwm: 10, dir: 11, encA: 0 },
  { name: 'tendon-b', slice: 6, pwm: 12, dir: 13, encA: 2 },
  { name: 'main', slice: 7, pwm: 14, dir: 15, encA: 4 },
  { name: 'locking-a', slice: 0, pwm: 16, dir: 17, encA: 6 },
  { name: 'locking-b', slice: 1, pwm: 18, dir: 19, encA: 8 },
];

/** The pressure channels: regulator set point (slice 2, A or B), vent pin, ADC input. */
export const CHANNELS = [
  { name: 'main', slice: 2, channelB: false, pin: 20, vent: 22, adc: 0 },
  { name: 'locking', slice: 2, channelB: true, pin: 21, vent: 28, adc: 1 },
];

/**
 * The motors: a geared DC motor's encoder at full duty turns 5000 counts a
 * second (a 25 mm gearmotor's reel at about 180 rpm with 1633 counts a
 * turn), reached with a 20 ms time constant. Every reel has the same part.
 */
export const MOTOR_FREE_COUNTS_PER_S = 5000;
export const MOTOR_TAU_S = 0.02;

/**
 * The pressure parts that src/calib.rs assumes: a regulator of 0-100 kPa
 * over its command (here the PWM duty), a first-order response (100 ms);
 * a vented channel falls to 0 (50 ms); a 0.5-4.5 V transducer for 0-100 kPa
 * divided by 2/3 into a 12-bit ADC of 3.3 V reference.
 */
export const REGULATOR_FULL_SCALE_PA = 100_000;
export const REGULATOR_TAU_S = 0.1;
export const VENT_TAU_S = 0.05;

/** The ADC code of a gauge pressure at the transducer (clamped to 12 bits). */
export function adcCode(pa) {
  const sensorV = Math.min(5, Math.max(0, 0.5 + (4.0 * pa) / 100_000));
  const code = Math.round(((sensorV * 2) / 3 / 3.3) * 4096);
  return Math.min(4095, Math.max(0, code));
}

/** Quadrature levels [A, B] of a count: counting up, B leads A (00, 01, 11, 10 as AB). */
export function quadrature(count) {
  const phase = ((count % 4) + 4) % 4;
  return [[false, false], [false, true], [true, true], [true, false]][phase];
}

/** The duty (0 to 1) a PWM slice's channel puts on its pin, from its registers. */
function pwmDuty(mcu, slice, channelB, pin) {
  if (mcu.gpio[pin].functionSelect !== FUNCTION_PWM) return 0;
  const ch = mcu.pwm.channels[slice];
  if (!(ch.csr & 1)) return 0; // slice disabled: output stays low
  const cc = channelB ? ch.cc >>> 16 : ch.cc & 0xffff;
  return Math.min(cc, ch.top + 1) / (ch.top + 1);
}

/** The rig the firmware drives, advanced in emulated time. */
class Rig {
  constructor(mcu, catchUpPio, stepPio) {
    this.mcu = mcu;
    this.catchUpPio = catchUpPio;
    this.stepPio = stepPio;
    this.reels = REELS.map((r) => ({ ...r, v: 0, x: 0, count: 0 }));
    this.channels = CHANNELS.map((c) => ({ ...c, pa: 0 }));
    for (const r of this.reels) this.emit(r);
    for (const c of this.channels) mcu.adc.channelValues[c.adc] = adcCode(c.pa);
  }

  emit(r) {
    const [a, b] = quadrature(r.count);
    this.mcu.gpio[r.encA].setInputValue(a);
    this.mcu.gpio[r.encA + 1].setInputValue(b);
  }

  /** Advance by `dt` seconds of emulated time. */
  advance(dt) {
    const { mcu } = this;
    for (const r of this.reels) {
      const duty = pwmDuty(mcu, r.slice, false, r.pwm);
      const dir = mcu.gpio[r.dir].outputValue ? 1 : -1;
      const target = duty * dir * MOTOR_FREE_COUNTS_PER_S;
      r.v += (target - r.v) * (1 - Math.exp(-dt / MOTOR_TAU_S));
      r.x += r.v * dt;
      const want = Math.floor(r.x);
      // One edge at a time, each seen by the PIO before the next.
      if (r.count !== want) this.catchUpPio();
      while (r.count !== want) {
        r.count += want > r.count ? 1 : -1;
        this.emit(r);
        for (let i = 0; i < 16; i++) this.stepPio();
      }
    }
    for (const c of this.channels) {
      const vented = mcu.gpio[c.vent].outputValue;
      const target = vented ? 0 : pwmDuty(mcu, c.slice, c.channelB, c.pin) * REGULATOR_FULL_SCALE_PA;
      const tau = vented ? VENT_TAU_S : REGULATOR_TAU_S;
      c.pa += (target - c.pa) * (1 - Math.exp(-dt / tau));
      mcu.adc.channelValues[c.adc] = adcCode(c.pa);
    }
  }
}

// ----- the emulator --------------------------------------------------------------

/** Emulated ns per core clock cycle (125 MHz, the firmware's clk_sys). */
const CYCLE_NS = 8;
/** The rig advances every 100 us of emulated time. */
const RIG_PERIOD_NS = 100_000;
/** Emulated time run between looks at the wall clock and the I/O. */
const SLICE_NS = 1_000_000;
/** Wall time one slice may take before the bridge gives up on the emulation (ms). */
const STUCK_MS = 5000;
/** The most PIO cycles run to bring the PIO up to the core's time (see catchUpPio). */
const PIO_CATCH_UP = 96;
/** How far the emulated clock may run ahead of the wall clock in a burst. */
const MAX_CREDIT_NS = 2_000_000;
/** Device time run before the terminal's path is given (see announce). */
const WARM_UP_NS = 300_000_000;

/**
 * The control loop's body: the poll function of embassy's main task (one
 * call a period once started: host frames, the core's step, the frames
 * out), found by name in the ELF's symbols.
 */
export const CONTROL_LOOP_SYMBOL = ['____embassy_main_task_inner_function', 'closure'];

/** The control period (us), src/main.rs's STEP. */
const STEP_US = 1000;

export class Emulator {
  /**
   * `stepEntry`: the address of the control loop's body, or null.
   * `xipMissCycles`: core cycles a flash read that misses the XIP cache
   * costs (0: every flash read as fast as SRAM, as rp2040js has it).
   */
  constructor(bootrom, segments, stepEntry = null, xipMissCycles = 0) {
    this.sim = new Simulator();
    this.mcu = this.sim.rp2040;
    this.clock = this.sim.clock;
    // rp2040js logs every access to a peripheral it does not model (the
    // ring oscillator, the voltage regulator): errors only.
    this.mcu.logger = new ConsoleLogger(LogLevel.Error, true);
    this.mcu.loadBootrom(bootrom); // resets the chip and erases the flash
    for (const [offset, bytes] of segments) this.mcu.flash.set(bytes, offset);
    // The PIO blocks run on the core's clock, not on timers of their own:
    // each is brought up to the core's time whenever the core touches it
    // (and before the rig changes a pin it reads). See catchUpPio.
    this.pioNs = 0;
    for (const pio of this.mcu.pio) {
      pio.run = () => {};
      const read = pio.readUint32.bind(pio);
      const write = pio.writeUint32.bind(pio);
      pio.readUint32 = (offset) => {
        this.catchUpPio();
        return read(offset);
      };
      pio.writeUint32 = (offset, value) => {
        this.catchUpPio();
        write(offset, value);
      };
    }
    this.stopped = null; // why the firmware stopped, once it has
    this.mcu.onBreak = (code) => {
      this.stopped = `the firmware stopped at a breakpoint (code ${code}, PC 0x${this.mcu.core.PC.toString(16)}): a panic`;
    };
    const watchdog = this.mcu.peripherals[0x40058];
    watchdog.onWatchdogTrigger = () => {
      this.stopped = `the hardware watchdog reset the chip at ${(this.clock.nanos / 1e6).toFixed(1)} ms: the control loop stalled`;
      // rp2040js leaves the expired watchdog's alarm due at once, again and
      // again, for a handler that resets the chip; this one stops it.
      watchdog.alarm.enable = false;
      watchdog.timer.enable = false;
    };
    this.rig = new Rig(this.mcu, () => this.catchUpPio(), () => this.stepPio());
    const rigAlarm = this.clock.createAlarm(() => {
      this.rig.advance(RIG_PERIOD_NS * 1e-9);
      rigAlarm.schedule(RIG_PERIOD_NS);
    });
    rigAlarm.schedule(RIG_PERIOD_NS);
    // What the core did: cycles executed, and its stretches between sleeps.
    this.cycles = 0;
    this.busyStart = null;
    this.busy = { count: 0, sumNs: 0, maxNs: 0 };
    // The control loop's body, call by call: from its entry to the return
    // to its caller (interrupts that preempt it included, as on the chip),
    // the first call (start-up, then the first period) left out.
    this.stepEntry = stepEntry;
    this.stepReturn = null; // [return address, stack pointer] while inside
    this.stepStartNs = 0;
    this.steps = { calls: 0, count: 0, sumNs: 0, maxNs: 0, late: 0, expectedNs: null };
    // The XIP cache (RP2040 datasheet 2.6.3: 16 KiB, two ways, 8-byte
    // lines) in front of the flash, when its misses are to cost time.
    this.xip = { missCycles: xipMissCycles, tags: new Int32Array(2048).fill(-1), lru: new Uint8Array(1024), hits: 0, misses: 0 };
    this.penalty = 0;
    if (xipMissCycles > 0) {
      const mcu = this.mcu;
      for (const name of ['readUint8', 'readUint16', 'readUint32']) {
        const read = mcu[name].bind(mcu);
        mcu[name] = (address) => {
          if (address >>> 24 === 0x10) this.xipAccess(address);
          return read(address);
        };
      }
    }
    this.mcu.core.PC = FLASH_START;
  }

  /** A read through the cached flash window: a hit, or a miss that costs time. */
  xipAccess(address) {
    const line = (address & 0xffffff) >>> 3;
    const set = line & 1023;
    const tag = line >>> 10;
    const { xip } = this;
    const way = xip.tags[2 * set] === tag ? 0 : xip.tags[2 * set + 1] === tag ? 1 : -1;
    if (way >= 0) {
      xip.hits++;
      xip.lru[set] = 1 - way; // the other way goes next
      return;
    }
    xip.misses++;
    const victim = xip.lru[set];
    xip.tags[2 * set + victim] = tag;
    xip.lru[set] = 1 - victim;
    this.penalty += xip.missCycles;
  }

  /**
   * Step the PIO blocks one cycle per core cycle since they last ran, at
   * most PIO_CATCH_UP cycles: with its input pins unchanged the encoder
   * program repeats a 7-cycle loop, pushing the same count, so once its
   * 8-entry FIFO is full (56 cycles) further cycles change nothing that
   * the core can see. (The rig catches up before it changes a pin.)
   */
  catchUpPio() {
    const cycles = Math.min(Math.floor((this.clock.nanos - this.pioNs) / CYCLE_NS), PIO_CATCH_UP);
    for (let i = 0; i < cycles; i++) this.stepPio();
    this.pioNs = this.clock.nanos;
  }

  stepPio() {
    for (const pio of this.mcu.pio) {
      if (pio.stopped) continue;
      for (const m of pio.machines) if (m.enabled) m.step();
      pio.checkChangedPins();
    }
  }

  /** Note the control loop's body entering and returning (before `core` runs its next instruction). */
  trackStep(core) {
    const pc = core.PC & ~1;
    if (this.stepReturn === null) {
      if (pc !== this.stepEntry) return;
      this.stepReturn = [core.LR & ~1, core.SP];
      this.stepStartNs = this.clock.nanos;
      const st = this.steps;
      if (st.calls > 0) {
        // Late: it started more than a period after it was due (as
        // src/main.rs counts late steps).
        st.expectedNs = st.expectedNs === null ? this.clock.nanos : st.expectedNs + STEP_US * 1e3;
        if (this.clock.nanos > st.expectedNs + STEP_US * 1e3) {
          st.late++;
          st.expectedNs = this.clock.nanos;
        }
      }
    } else if (pc === this.stepReturn[0] && core.SP === this.stepReturn[1]) {
      const st = this.steps;
      if (st.calls > 0) {
        const ns = this.clock.nanos - this.stepStartNs;
        st.count++;
        st.sumNs += ns;
        st.maxNs = Math.max(st.maxNs, ns);
      }
      st.calls++;
      this.stepReturn = null;
    }
  }

  /**
   * Every PWM slice that is running: its counter's top, its divider and
   * the frequency they give at 125 MHz (phase-correct mode counts up and
   * down, halving it).
   */
  pwmSettings() {
    const out = [];
    this.mcu.pwm.channels.forEach((ch, slice) => {
      if (!(ch.csr & 1)) return;
      const div = (ch.div >>> 4) + (ch.div & 0xf) / 16;
      const phaseCorrect = (ch.csr >>> 1) & 1;
      const hz = 125e6 / ((ch.top + 1) * (div === 0 ? 256 : div) * (phaseCorrect ? 2 : 1));
      out.push({ slice, top: ch.top, div, phase_correct: !!phaseCorrect, hz });
    });
    return out;
  }

  /** Run until the emulated clock reaches `targetNs` (or the firmware stops). */
  runUntil(targetNs) {
    const { core } = this.mcu;
    const { clock } = this;
    const started = Date.now();
    let spins = 0;
    while (clock.nanos < targetNs && this.stopped === null) {
      // A guard against the emulation itself hanging (one slice is a
      // millisecond of device time, normally a few of wall time).
      if ((++spins & 0xffff) === 0 && Date.now() - started > STUCK_MS) {
        this.stopped =
          `the emulator spent ${STUCK_MS / 1000} s of wall time short of ${(targetNs / 1e6).toFixed(3)} ms of device time ` +
          `(at ${(clock.nanos / 1e6).toFixed(3)} ms, PC 0x${core.PC.toString(16)}, ${core.waiting ? 'asleep' : 'running'})`;
        break;
      }
      if (core.waiting) {
        if (this.busyStart !== null) {
          const ns = clock.nanos - this.busyStart;
          this.busy.count++;
          this.busy.sumNs += ns;
          this.busy.maxNs = Math.max(this.busy.maxNs, ns);
          this.busyStart = null;
        }
        // Asleep (WFE / WFI): on to the next event.
        const toAlarm = clock.nextAlarm ? clock.nanosToNextAlarm : Infinity;
        clock.tick(Math.max(0, Math.min(toAlarm, targetNs - clock.nanos)));
      } else {
        if (this.busyStart === null) this.busyStart = clock.nanos;
        if (this.stepEntry !== null) this.trackStep(core);
        const cycles = core.executeInstruction() + this.penalty;
        this.penalty = 0;
        this.cycles += cycles;
        clock.tick(cycles * CYCLE_NS);
      }
    }
  }
}

// ----- USB CDC to the pseudo-terminal --------------------------------------------------

const CDC_DTR = 1;
const CDC_RTS = 2;

/** DPRAM buffer control of an OUT endpoint, and its bits (RP2040 datasheet 4.1.2.5). */
const EP_OUT_BUFFER_CONTROL = (endpoint) => 0x84 + endpoint * 8;
const BUF_CTRL_AVAILABLE = 1 << 10;

/**
 * The emulated USB host's CDC port, with the CDC OUT endpoint as a real
 * host drives it: a buffer the device arms stays armed (AVAILABLE) until
 * the host has bytes for it, and is handed back FULL with AVAILABLE
 * cleared at once. (rp2040js clears AVAILABLE when the buffer is armed and
 * answers every read within 10 us, with no bytes if it has none; a driver
 * that waits for AVAILABLE to clear, as embassy-rp's does, then takes the
 * buffer's stale bytes as a packet.)
 */
export class Port {
  constructor(mcu) {
    this.cdc = new USBCDC(mcu.usbCtrl);
    this.usb = mcu.usbCtrl;
    this.dpram = mcu.usbDPRAMView;
    this.queue = []; // host bytes not yet in the CDC's FIFO
    this.pendingRead = null; // an armed OUT buffer waiting for bytes
    this.connected = false;
    this.hostOpen = false;
    const answer = this.usb.onEndpointRead;
    this.answer = answer;
    this.usb.onEndpointRead = (endpoint, size) => {
      if (endpoint !== this.cdc.outEndpoint) {
        answer(endpoint, size);
        return;
      }
      this.setAvailable(endpoint, true);
      this.feed();
      if (this.cdc.txFIFO.empty) this.pendingRead = [endpoint, size];
      else answer(endpoint, size);
    };
    const finishRead = this.usb.finishRead.bind(this.usb);
    this.usb.finishRead = (endpoint, buffer) => {
      if (endpoint === this.cdc.outEndpoint) this.setAvailable(endpoint, false);
      finishRead(endpoint, buffer);
    };
    this.cdc.onDeviceConnected = () => {
      this.connected = true;
      this.connectedNs = mcu.clock.nanos;
      this.setLines();
      this.onConnected?.();
    };
  }

  setAvailable(endpoint, on) {
    const reg = EP_OUT_BUFFER_CONTROL(endpoint);
    const v = this.dpram.getUint32(reg, true);
    this.dpram.setUint32(reg, on ? v | BUF_CTRL_AVAILABLE : v & ~BUF_CTRL_AVAILABLE, true);
  }

  feed() {
    const fifo = this.cdc.txFIFO;
    while (this.queue.length > 0 && !fifo.full) this.cdc.sendSerialByte(this.queue.shift());
  }

  /** Bytes from the host. */
  write(bytes) {
    for (const b of bytes) this.queue.push(b);
    this.feed();
    if (this.pendingRead && !this.cdc.txFIFO.empty) {
      const [endpoint, size] = this.pendingRead;
      this.pendingRead = null;
      this.answer(endpoint, size);
    }
  }

  /** The host opened or closed its end: DTR (and RTS) follow, as a USB host sets them. */
  setHostOpen(open) {
    this.hostOpen = open;
    if (this.connected) this.setLines();
  }

  setLines() {
    this.cdc.cdcSetControlLineState(this.hostOpen ? CDC_DTR | CDC_RTS : 0);
  }
}

/**
 * The pseudo-terminal helper (pty_relay.py): bytes to the host on its
 * stdin; its records (path, open, close, host bytes) on its stdout, in
 * order, so a host's DTR comes before what it writes.
 */
function startRelay(onPath, onOpen, onBytes) {
  const child = spawn('python3', [path.join(HERE, 'pty_relay.py')], { stdio: ['pipe', 'pipe', 'inherit'] });
  child.on('error', (e) => {
    process.stderr.write(`vine-emulator: cannot start the pseudo-terminal helper (python3): ${e.code ?? e.message}\n`);
    process.exit(2);
  });
  child.on('exit', (code) => {
    if (!exiting) {
      process.stderr.write(`vine-emulator: the pseudo-terminal helper exited (${code})\n`);
      process.exit(1);
    }
  });
  let pending = Buffer.alloc(0);
  child.stdout.on('data', (chunk) => {
    pending = Buffer.concat([pending, chunk]);
    while (pending.length >= 3) {
      const len = pending.readUInt16BE(1);
      if (pending.length < 3 + len) break;
      const kind = String.fromCharCode(pending[0]);
      const body = pending.subarray(3, 3 + len);
      pending = pending.subarray(3 + len);
      if (kind === 'P') onPath(body.toString('utf8'));
      else if (kind === 'O') onOpen(true);
      else if (kind === 'C') onOpen(false);
      else if (kind === 'D') onBytes(body);
    }
  });
  return child;
}

// ----- main ------------------------------------------------------------------------

let exiting = false;

function main() {
  const args = parseArgs(process.argv.slice(2));
  // A release ELF with its debug information is about 2 MiB.
  const elf = readRegular(args.elf, 'firmware', 256 << 20);
  const stepEntry = findFunction(elf, CONTROL_LOOP_SYMBOL);
  if (stepEntry === null) {
    process.stderr.write('vine-emulator: no control loop symbol in the ELF (stripped?): no step times\n');
  }
  const emu = new Emulator(loadBootrom(), flashSegments(elf, args.elf), stepEntry, args.xipMissCycles);
  const port = new Port(emu.mcu);
  let ptyPath = null;
  let announced = false;
  // Wall and device time when the path was given.
  let ready = null;
  let hostOpen = false;
  let toHost = 0;
  // The path is given once the device has enumerated and has run for
  // WARM_UP_NS (the first stretch of emulation runs slowly, while Node
  // compiles the emulator), as a board appears some time after power-up.
  const announce = () => {
    if (announced || ptyPath === null || !port.connected || emu.clock.nanos < WARM_UP_NS) return;
    announced = true;
    ready = [wallNs(), emu.clock.nanos];
    process.stdout.write(`${ptyPath}\n`);
    process.stderr.write(
      `vine-emulator: ${path.basename(args.elf)} on ${ptyPath} (USB CDC enumerated at ${(port.connectedNs / 1e6).toFixed(1)} ms of device time); Ctrl-C stops\n`,
    );
  };
  const relay = startRelay(
    (p) => {
      ptyPath = p;
      announce();
    },
    (open) => {
      hostOpen = open;
      port.setHostOpen(open);
    },
    (bytes) => port.write(bytes),
  );
  port.onConnected = announce;
  port.cdc.onSerialData = (buffer) => {
    // Nobody has the port open: the bytes go nowhere, as on a closed port.
    if (!hostOpen) return;
    toHost += buffer.length;
    relay.stdin.write(Buffer.from(buffer));
  };

  const wallStart = process.hrtime.bigint();
  const wallNs = () => Number(process.hrtime.bigint() - wallStart);
  // The slowest rate (device time over wall time) over a second of wall time.
  let slowest = Infinity;
  let windowWall = 0;
  let windowDevice = 0;
  /** What the run measured, for the summary line and its JSON twin. */
  const measured = () => {
    const b = emu.busy;
    const device = emu.clock.nanos / 1e9;
    return {
      device_s: device,
      wall_s: wallNs() / 1e9,
      // Since the terminal's path was given: what a host saw.
      ready_rate: ready && wallNs() > ready[0] ? (emu.clock.nanos - ready[1]) / (wallNs() - ready[0]) : null,
      slowest_second_rate: Number.isFinite(slowest) ? slowest : null,
      core_cycles: emu.cycles,
      core_busy: (emu.cycles * CYCLE_NS) / 1e9 / Math.max(device, 1e-9),
      wakes: b.count,
      longest_wake_us: b.maxNs / 1e3,
      mean_wake_us: b.count ? b.sumNs / b.count / 1e3 : 0,
      bytes_to_host: toHost,
      steps: emu.steps.count,
      step_max_us: emu.steps.maxNs / 1e3,
      step_mean_us: emu.steps.count ? emu.steps.sumNs / emu.steps.count / 1e3 : 0,
      late_steps: emu.steps.late,
      xip_miss_cycles: emu.xip.missCycles,
      xip_hits: emu.xip.hits,
      xip_misses: emu.xip.misses,
      pwm: emu.pwmSettings(),
    };
  };
  const summary = () => {
    const m = measured();
    const rate = m.device_s / m.wall_s;
    return (
      `vine-emulator: ${m.device_s.toFixed(3)} s of device time in ${m.wall_s.toFixed(3)} s of wall time ` +
      `(rate ${rate.toFixed(3)}, ${m.ready_rate === null ? 'never ready' : `${m.ready_rate.toFixed(3)} since ready`}, ` +
      `slowest second ${m.slowest_second_rate === null ? 'none' : m.slowest_second_rate.toFixed(3)}); ` +
      `core busy ${(m.core_busy * 100).toFixed(1)} % (${m.core_cycles} cycles at 125 MHz); ` +
      `control step longest ${m.step_max_us.toFixed(1)} us, mean ${m.step_mean_us.toFixed(1)} us over ${m.steps}, ${m.late_steps} late; ` +
      `longest run between sleeps ${m.longest_wake_us.toFixed(1)} us, mean ${m.mean_wake_us.toFixed(1)} us over ${m.wakes}; ` +
      `${m.bytes_to_host} bytes to the host`
    );
  };
  const stop = (code, why) => {
    exiting = true;
    if (why) process.stderr.write(`vine-emulator: ${why}\n`);
    process.stderr.write(`${summary()}\n`);
    process.stderr.write(`vine-emulator: summary ${JSON.stringify(measured())}\n`);
    relay.kill('SIGTERM');
    process.exit(code);
  };
  process.on('SIGINT', () => stop(0));
  process.on('SIGTERM', () => stop(0));
  if (args.statsEvery > 0) {
    setInterval(() => process.stderr.write(`${summary()}\n`), args.statsEvery * 1000);
  }

  // Device time advances by at most the wall time that passed (with
  // MAX_CREDIT_NS of slack for the event loop's jitter), and what the
  // emulator could not keep up with is lost, never made up: the device's
  // clock never runs faster than the wall clock, over any stretch longer
  // than the slack.
  let credit = 0;
  let last = wallNs();
  const slice = () => {
    const now = wallNs();
    credit = Math.min(credit + (now - last), MAX_CREDIT_NS);
    last = now;
    const start = emu.clock.nanos;
    if (credit > 0) emu.runUntil(start + Math.min(credit, SLICE_NS));
    credit -= emu.clock.nanos - start;
    if (emu.stopped !== null) {
      stop(1, emu.stopped);
      return;
    }
    announce();
    windowDevice += emu.clock.nanos - start;
    if (now - windowWall >= 1e9) {
      if (windowWall > 0) slowest = Math.min(slowest, windowDevice / (now - windowWall));
      windowWall = now;
      windowDevice = 0;
    }
    if (credit < SLICE_NS / 2) setTimeout(slice, 1);
    else setImmediate(slice);
  };
  slice();
}

if (process.argv[1] && fileURLToPath(import.meta.url) === path.resolve(process.argv[1])) main();
