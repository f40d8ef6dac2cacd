"""`eva listen`, `eva eval speech`, `eva audio devices`, `eva models download vosk LANG`."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from app.cli import Commands, add_common, tell_left_out
from app.cli_args import decimal
from app.json_out import strict_json

# speech.commands' LANGUAGES, written out so that building the parser does not import the
# command languages; tests/test_cli.py checks they agree.
LANGUAGES = ("en", "de")


def register(cli: Commands) -> None:
    listen = cli.top.add_parser("listen", help="print what the recogniser hears, and its intents")
    add_common(listen)
    _engine_flags(listen)
    listen.add_argument("--wav", metavar="FILE", action="append", help="decode WAV file(s)")
    listen.add_argument("--device", help="microphone index or name (default: the default input)")
    listen.set_defaults(handler=_listen)

    speech = cli.eval.add_parser("speech", help="intent accuracy of a recogniser on WAV files")
    add_common(speech)
    _engine_flags(speech)
    speech.add_argument("--manifest", required=True, metavar="CSV", help="columns file,transcript")
    speech.add_argument("--json", metavar="OUT", help="write the scores as JSON")
    speech.set_defaults(handler=_eval_speech)

    audio = cli.top.add_parser("audio", help="audio devices")
    audio_sub = audio.add_subparsers(dest="audio_command", required=True, metavar="ACTION")
    devices = audio_sub.add_parser("devices", help="list the microphones")
    devices.set_defaults(handler=_devices)

    models = cli.top.add_parser("models", help="speech models")
    models_sub = models.add_subparsers(dest="models_command", required=True, metavar="ACTION")
    download = models_sub.add_parser("download", help="fetch a model with its own downloader")
    download.add_argument("kind", choices=("vosk",))
    download.add_argument("lang", help="language code, e.g. en-us or de")
    download.set_defaults(handler=_download)


def _engine_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--engine", choices=("auto", "whisper", "vosk", "pocketsphinx"), default="auto"
    )
    parser.add_argument("--language", choices=LANGUAGES, default="en")
    parser.add_argument("--vosk-model", metavar="DIR", help="vosk model folder")
    parser.add_argument(
        "--whisper-model", metavar="DIR", help="CTranslate2 Whisper folder (default: tiny.en)"
    )
    parser.add_argument(
        "--threshold", type=decimal(0, 1), help="minimum confidence (default: the engine's own)"
    )
    parser.add_argument(
        "--adaptation",
        choices=("none", "espeak"),
        default="none",
        help="pocketsphinx's model as shipped, or adapted to espeak-ng voices",
    )


def _recognizer(args: argparse.Namespace):
    from speech.commands import command_language
    from speech.engines import EngineError, make_recognizer

    language = command_language(args.language)
    try:
        recognizer = make_recognizer(
            args.engine,
            language,
            args.vosk_model,
            args.adaptation,
            args.whisper_model,
            args.language,
        )
    except EngineError as error:
        print(f"eva: {error}", file=sys.stderr)
        return language, None
    if args.threshold is None:
        args.threshold = getattr(recognizer, "threshold", 0.0)
    return language, recognizer


def _listen(args: argparse.Namespace) -> int:
    language, recognizer = _recognizer(args)
    if recognizer is None:
        return 2
    try:
        return _hear(args, language, recognizer)
    finally:
        recognizer.close()  # a model freed at exit, not at the interpreter's teardown


def _hear(args: argparse.Namespace, language, recognizer) -> int:
    """Print what `recognizer` makes of each WAV, or of the microphone until Ctrl-C."""
    from hardware.protocols import DeviceError
    from speech.audio import AudioError, read_wav
    from speech.engines import listen, understand

    status = 0

    def show(utterance) -> None:
        intent = understand(utterance, language, args.threshold)
        where = (
            f"[{utterance.start:.2f}-{utterance.end:.2f}] " if utterance.start is not None else ""
        )
        named = f"{intent.name} {json.dumps(intent.slots)}" if intent else "(no command)"
        print(f"{where}{utterance.text or '-'} ({utterance.confidence:.2f}) -> {named}", flush=True)

    if args.wav:
        for wav in args.wav:
            try:
                samples = read_wav(wav)
            except AudioError as error:  # the next file still gets its turn
                print(f"eva: {error}", file=sys.stderr)
                status = 2
                continue
            print(f"{wav}:")
            for utterance in listen(recognizer, [samples]):
                show(utterance)
        return status
    from hardware.microphone import Microphone

    microphone = Microphone(args.device)
    try:
        microphone.open()
        print("listening (Ctrl-C ends)", file=sys.stderr)
        for utterance in listen(recognizer, microphone.chunks()):
            show(utterance)
    except DeviceError as error:
        print(f"eva: {error}", file=sys.stderr)
        return 2
    finally:
        microphone.close()
    return 0


def _eval_speech(args: argparse.Namespace) -> int:
    from speech.evaluate import evaluate

    language, recognizer = _recognizer(args)
    if recognizer is None:
        return 2
    from app.progress import TerminalBar

    skipped: list[str] = []
    bar = TerminalBar(f"decoding {args.manifest}", unit="file")
    try:
        scores = evaluate(
            args.manifest, recognizer, language, args.threshold, progress=bar, skipped=skipped
        )
    finally:  # also before the error of a manifest with no usable file
        bar.finish()
        tell_left_out(skipped, args.manifest)
    text = strict_json(scores.as_json(), indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    return 0


def _devices(args: argparse.Namespace) -> int:
    from hardware.microphone import input_devices
    from hardware.protocols import DeviceError

    try:
        devices = input_devices()
    except DeviceError as error:
        print(f"eva: {error}", file=sys.stderr)
        return 2
    if not devices:
        print("no audio input devices")
    for device in devices:
        print(f"{device.index}: {device.name} ({device.channels} ch, {device.default_rate:g} Hz)")
    return 0


def _download(args: argparse.Namespace) -> int:
    """vosk's own downloader, into $VOSK_MODEL_DIRS' usual place; its sys.exit is caught."""
    try:
        import vosk
    except ImportError:
        print("eva: vosk is not installed (pip install vosk)", file=sys.stderr)
        return 2
    try:
        model = vosk.Model(lang=args.lang)
    except SystemExit:
        print(f"eva: vosk has no model for language {args.lang!r}", file=sys.stderr)
        return 2
    except Exception as error:  # network errors from requests/urllib
        print(f"eva: could not download a vosk model for {args.lang!r}: {error}", file=sys.stderr)
        return 2
    del model
    cache = os.path.expanduser("~/.cache/vosk")
    print(f"downloaded to {cache}; point speech.vosk_model or VOSK_MODEL_PATH at its folder")
    return 0
