" Formatting .tnet buffers with `tnetc fmt` ('formatexpr', so `gq` works; `gggqG` formats all).

" The tnetc command: g:tnetc_path, else `tnetc` on PATH.
function! tnet#tnetc() abort
  return shellescape(expand(get(g:, 'tnetc_path', 'tnetc')))
endfunction

" Format lines v:lnum to v:lnum + v:count - 1 with `tnetc fmt -`. On a syntax error the lines stay
" as they are and the first message is shown.
function! tnet#format() abort
  if mode() =~# '[iR]'
    return 1
  endif
  let l:first = v:lnum
  let l:last = v:lnum + v:count - 1
  let l:out = systemlist(tnet#tnetc() . ' fmt -', getline(l:first, l:last))
  if v:shell_error
    echohl ErrorMsg
    echomsg 'tnetc fmt: ' . get(l:out, 0, 'failed')
    echohl None
    return 0
  endif
  let l:extra = len(l:out) - (l:last - l:first + 1)
  if l:extra > 0
    call append(l:last, repeat([''], l:extra))
  elseif l:extra < 0
    call deletebufline('%', l:last + l:extra + 1, l:last)
  endif
  call setline(l:first, l:out)
  return 0
endfunction
