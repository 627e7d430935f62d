# TCP proxy adding a fixed one-way delay in each direction (order kept):
# python3 delayproxy.py LISTEN_PORT TARGET_HOST TARGET_PORT DELAY_MS
import asyncio, sys, time
lp, th, tp, d = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), float(sys.argv[4]) / 1000
async def pipe(r, w):
    q = asyncio.Queue()
    async def sender():
        while True:
            t, data = await q.get()
            if data is None:
                w.close(); return
            dt = t + d - time.monotonic()
            if dt > 0: await asyncio.sleep(dt)
            w.write(data); await w.drain()
    s = asyncio.create_task(sender())
    while True:
        data = await r.read(65536)
        await q.put((time.monotonic(), data if data else None))
        if not data: break
    await s
async def handle(r, w):
    tr, tw = await asyncio.open_connection(th, tp)
    await asyncio.gather(pipe(r, tw), pipe(tr, w), return_exceptions=True)
async def main():
    srv = await asyncio.start_server(handle, '127.0.0.1', lp)
    async with srv: await srv.serve_forever()
asyncio.run(main())
